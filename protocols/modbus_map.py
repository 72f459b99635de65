"""The FX3U Modbus device assignment, declared once as data.

Everything that turns a Modbus address into an FX3U device (the server, the HMI client, the
docs) reads these tables; no address arithmetic lives anywhere else. Bit tables are
docs/hardware.md#fx3u-modbus (tag M, FX3U-485ADP-MB manual JY997D26201); the word table is
the widely cited default layout (tag R: the manual page was not found). The TCP face uses the
serial slave's assignment because no vendor text for FX3U Modbus TCP was found
(docs/hardware.md#fx3u-modbus).

Run `python -m protocols.modbus_map` to print the generated part of docs/modbus.md.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from cellspec.devices import DeviceRef, format_device, parse_device
from cellspec.errors import DeviceError


class Encoding(enum.Enum):
    """How a register area holds its devices."""

    BIT = "one bit device per address"
    WORD = "one 16-bit device per register"
    PACKED_BITS = "16 bit devices per register, lowest device number in bit 0"
    DOUBLE_WORD = "one 32-bit device per two registers, low word first"


@dataclass(frozen=True, slots=True)
class Area:
    """A run of consecutive Modbus addresses mapped onto consecutive devices.

    start/count are PDU addresses (zero-based). first_index is the device index at `start`
    (X/Y indices are the octal number's value, as in DeviceMemory). writable is False where a
    write is refused with exception 02.
    """

    start: int
    count: int
    kind: str
    first_index: int
    encoding: Encoding
    writable: bool
    tag: str  # docs/hardware.md#fx3u-modbus source tag of this row (M/S/R)

    @property
    def stop(self) -> int:
        return self.start + self.count

    @property
    def devices_per_address(self) -> int:
        return 16 if self.encoding is Encoding.PACKED_BITS else 1

    @property
    def last_index(self) -> int:
        if self.encoding is Encoding.DOUBLE_WORD:
            return self.first_index + self.count // 2 - 1
        return self.first_index + self.count * self.devices_per_address - 1


def _bit(start: int, count: int, kind: str, first: int, *, writable: bool = True) -> Area:
    return Area(start, count, kind, first, Encoding.BIT, writable, "M")


def _reg(start: int, stop_incl: int, kind: str, first: int, enc: Encoding = Encoding.WORD) -> Area:
    return Area(start, stop_incl - start + 1, kind, first, enc, True, "R")


# Coils (FC 01/05/0F), docs/hardware.md#fx3u-modbus bit-device assignment (M).
COILS: tuple[Area, ...] = (
    _bit(0x0000, 7680, "M", 0),
    _bit(0x1E00, 512, "M", 8000),
    _bit(0x2000, 4096, "S", 0),
    _bit(0x3000, 512, "TS", 0),
    _bit(0x3200, 256, "CS", 0),
    _bit(0x3300, 256, "Y", 0),  # 0x3300 + n is Y with octal number n
)

# Discrete inputs (FC 02): the coils plus X, which exists only here (M).
DISCRETE_INPUTS: tuple[Area, ...] = (*COILS, _bit(0x3400, 256, "X", 0, writable=False))

_P = Encoding.PACKED_BITS
# Holding registers (FC 03/06/10/16/17) = input registers (FC 04), docs/hardware.md#fx3u-modbus
# word-device assignment (R). X registers are read-only (our choice, see docs/modbus.md): X are the
# cell's physical inputs, rewritten from the robot's switches every scan, and the bit map
# does not offer X as coils either.
HOLDING_REGISTERS: tuple[Area, ...] = (
    _reg(0x0000, 0x1F3F, "D", 0),
    _reg(0x1F40, 0x213F, "D", 8000),
    _reg(0x2140, 0x233F, "TN", 0),
    _reg(0x2340, 0x2407, "CN", 0),
    _reg(0x2408, 0x2477, "CN", 200, Encoding.DOUBLE_WORD),
    _reg(0x2478, 0x2657, "M", 0, _P),
    _reg(0x2658, 0x2677, "M", 8000, _P),
    _reg(0x2678, 0x2777, "S", 0, _P),
    _reg(0x2778, 0x2797, "TS", 0, _P),
    _reg(0x2798, 0x27A7, "CS", 0, _P),
    _reg(0x27A8, 0x27B7, "Y", 0, _P),
    Area(0x27B8, 16, "X", 0, _P, False, "R"),
    _reg(0x3000, 0xAFFF, "R", 0),
)
INPUT_REGISTERS: tuple[Area, ...] = HOLDING_REGISTERS


class Table(enum.Enum):
    """The four Modbus data tables."""

    COILS = "coils"
    DISCRETE_INPUTS = "discrete inputs"
    HOLDING_REGISTERS = "holding registers"
    INPUT_REGISTERS = "input registers"


TABLES: dict[Table, tuple[Area, ...]] = {
    Table.COILS: COILS,
    Table.DISCRETE_INPUTS: DISCRETE_INPUTS,
    Table.HOLDING_REGISTERS: HOLDING_REGISTERS,
    Table.INPUT_REGISTERS: INPUT_REGISTERS,
}


@dataclass(frozen=True, slots=True)
class FunctionSpec:
    """One supported function code and its quantity limits (docs/hardware.md#fx3u-modbus, M; spec
    v1.1b3)."""

    code: int
    name: str
    table: Table | None
    min_quantity: int = 0
    max_quantity: int = 0
    note: str = ""


FUNCTIONS: tuple[FunctionSpec, ...] = (
    FunctionSpec(0x01, "Read Coils", Table.COILS, 1, 2000),
    FunctionSpec(0x02, "Read Discrete Inputs", Table.DISCRETE_INPUTS, 1, 2000),
    FunctionSpec(0x03, "Read Holding Registers", Table.HOLDING_REGISTERS, 1, 125),
    FunctionSpec(0x04, "Read Input Registers", Table.INPUT_REGISTERS, 1, 125),
    FunctionSpec(0x05, "Write Single Coil", Table.COILS, 1, 1, "value 0x0000 or 0xFF00, else 03"),
    FunctionSpec(0x06, "Write Single Register", Table.HOLDING_REGISTERS, 1, 1),
    FunctionSpec(0x07, "Read Exception Status", None, note="M8060-M8067, bit n = M(8060 + n) (R)"),
    FunctionSpec(0x08, "Diagnostics", None, note="sub-functions 00-04, 0A-12; others 01"),
    FunctionSpec(0x0B, "Get Comm Event Counter", None, note="status 0000, event count"),
    FunctionSpec(0x0C, "Get Comm Event Log", None, note="up to 64 events, most recent first"),
    FunctionSpec(0x0F, "Write Multiple Coils", Table.COILS, 1, 1968),
    FunctionSpec(0x10, "Write Multiple Registers", Table.HOLDING_REGISTERS, 1, 123),
    FunctionSpec(0x11, "Report Slave ID", None, note="slave ID 0xF3, run 0xFF (RUN) / 0x00"),
    FunctionSpec(0x16, "Mask Write Register", Table.HOLDING_REGISTERS, 1, 1),
    FunctionSpec(
        0x17, "Read/Write Multiple Registers", Table.HOLDING_REGISTERS, 1, 125, "write 1-121"
    ),
)
FC17_MAX_WRITE = 121  # docs/hardware.md#fx3u-modbus (M): FC17 write 1-121
SLAVE_ID = 0xF3  # docs/hardware.md#fx3u-modbus (M): FC11 slave ID F3h


def find_area(table: Table, address: int) -> Area | None:
    """The area holding `address` in `table`, or None if the address is not mapped."""
    for area in TABLES[table]:
        if area.start <= address < area.stop:
            return area
    return None


# ---- device name → Modbus address (for the HMI client and for people) ----


# Plain T/C as a bit is the contact, as a word the current value.
_BIT_KIND = {"T": "TS", "C": "CS"}
_WORD_KIND = {"T": "TN", "C": "CN"}


def _ref(device: str | DeviceRef) -> DeviceRef:
    return parse_device(device) if isinstance(device, str) else device


def bit_address(device: str | DeviceRef, table: Table = Table.COILS) -> int:
    """Coil (or discrete-input) address of a bit device: bit_address("Y010") == 0x3308."""
    ref = _ref(device)
    kind = _BIT_KIND.get(ref.kind, ref.kind)
    for area in TABLES[table]:
        if area.kind == kind and area.first_index <= ref.index <= area.last_index:
            return area.start + ref.index - area.first_index
    raise DeviceError(f"{ref}: not in the Modbus {table.value} map (see docs/modbus.md)")


def register_address(device: str | DeviceRef) -> int:
    """Holding/input register address of a word device (the low word for CN200-CN255).

    register_address("D8340") == 0x1F40 + 340. Bit devices: use packed_register_address.
    """
    ref = _ref(device)
    kind = _WORD_KIND.get(ref.kind, ref.kind)
    for area in HOLDING_REGISTERS:
        if area.encoding is _P or area.kind != kind:
            continue
        if area.first_index <= ref.index <= area.last_index:
            step = 2 if area.encoding is Encoding.DOUBLE_WORD else 1
            return area.start + (ref.index - area.first_index) * step
    raise DeviceError(f"{ref}: not a word device in the Modbus register map (see docs/modbus.md)")


def packed_register_address(device: str | DeviceRef) -> tuple[int, int]:
    """(register address, bit number) of a bit device in the packed register areas."""
    ref = _ref(device)
    kind = _BIT_KIND.get(ref.kind, ref.kind)
    for area in HOLDING_REGISTERS:
        if area.encoding is _P and area.kind == kind and area.first_index <= ref.index:
            offset = ref.index - area.first_index
            if offset < 16 * area.count:
                return area.start + offset // 16, offset % 16
    raise DeviceError(f"{ref}: not a bit device in the Modbus register map (see docs/modbus.md)")


# ---- the generated part of docs/modbus.md ----

DOC_BEGIN = "<!-- BEGIN GENERATED: python -m protocols.modbus_map -->"
DOC_END = "<!-- END GENERATED -->"


def _devices(area: Area) -> str:
    if area.encoding is Encoding.DOUBLE_WORD:
        return f"{format_device(area.kind, area.first_index)}-{area.last_index}"
    last = format_device(area.kind, area.last_index)
    first = format_device(area.kind, area.first_index)
    return f"{first}-{last.removeprefix(area.kind)}"


def _row(area: Area, table: Table) -> str:
    span = f"0x{area.start:04X}-0x{area.stop - 1:04X}"
    if table is Table.DISCRETE_INPUTS:
        rw = "read"
    else:
        rw = "read/write" if area.writable else "read-only (writes: 02)"
    return f"| {span} | {_devices(area)} | {area.encoding.value} | {rw} | {area.tag} |"


def render_doc_section() -> str:
    """The function-code table and the address map tables, as docs/modbus.md holds them."""
    lines = [DOC_BEGIN, "", "### Function codes", ""]
    lines += ["| code | name | table | quantity | note |", "|---|---|---|---|---|"]
    for fn in FUNCTIONS:
        where = fn.table.value if fn.table else "-"
        qty = f"{fn.min_quantity}-{fn.max_quantity}" if fn.max_quantity else "-"
        lines.append(f"| 0x{fn.code:02X} | {fn.name} | {where} | {qty} | {fn.note} |")
    for table, areas in TABLES.items():
        if table is Table.INPUT_REGISTERS:
            continue  # same areas as the holding registers (stated below)
        title = table.value.capitalize()
        if table is Table.HOLDING_REGISTERS:
            title += " (= input registers, FC 04 reads the same map)"
        lines += ["", f"### {title}", ""]
        lines += ["| address | devices | encoding | access | tag |", "|---|---|---|---|---|"]
        lines += [_row(a, table) for a in areas]
    lines += ["", "Addresses not listed answer exception 02.", "", DOC_END]
    return "\n".join(lines)


if __name__ == "__main__":
    print(render_doc_section())
