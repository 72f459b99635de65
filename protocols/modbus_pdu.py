"""Modbus request handling: request PDU bytes + DeviceMemory → response PDU bytes.

Pure (no I/O), after h11: the server owns the socket and calls `handle_pdu` at END of scan.
Checks follow the state diagrams of the Modbus Application Protocol v1.1b3, in their order:
function code (01), then quantity, byte count and value (03), then address (02), then
execution (04). Everything is validated before anything is written, so a refused request
never leaves a partial write behind. Quantity limits are the FX3U-485ADP-MB's
(docs/hardware.md#fx3u-modbus, M), declared in `modbus_map.FUNCTIONS`. An `AccessPolicy`
(modbus_access) may refuse write functions (01, checked with the function code) or write
addresses (02, checked with the addresses).
"""

from __future__ import annotations

import logging
import sys
from array import array

from cellspec.devices import C32_FIRST, to_s32
from emulator.plc.devices import DeviceMemory
from protocols.modbus_access import OPEN, AccessPolicy
from protocols.modbus_diag import DIAGNOSTIC_REGISTER, EXCEPTION_STATUS_FIRST_M, Diagnostics
from protocols.modbus_map import (
    FC17_MAX_WRITE,
    FUNCTIONS,
    SLAVE_ID,
    Area,
    Encoding,
    Table,
    find_area,
)

log = logging.getLogger(__name__)

ILLEGAL_FUNCTION = 0x01
ILLEGAL_DATA_ADDRESS = 0x02
ILLEGAL_DATA_VALUE = 0x03
SERVER_DEVICE_FAILURE = 0x04

_LIMITS = {fn.code: (fn.min_quantity, fn.max_quantity) for fn in FUNCTIONS}
_SWAP = sys.byteorder == "little"  # register values go on the wire big-endian


class RequestRefused(Exception):
    """A request the server answers with an exception code (only inside this module; named so
    it does not shadow pymodbus's ModbusException)."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


def exception_pdu(function: int, code: int) -> bytes:
    """Exception response: function code with bit 7 set, then the exception code."""
    return bytes(((function & 0x7F) | 0x80, code))


def handle_pdu(
    pdu: bytes,
    memory: DeviceMemory,
    *,
    running: bool,
    access: AccessPolicy = OPEN,
    diag: Diagnostics | None = None,
) -> bytes:
    """Apply one request to memory and return the response PDU (never raises).

    `diag` holds the server's counters for FC08/0B/0C (a fresh one when None); listen-only
    mode and the event log are kept by `Diagnostics.serve`, around this function."""
    if not pdu:
        return exception_pdu(0, ILLEGAL_DATA_VALUE)
    function = pdu[0]
    handler = _HANDLERS.get(function)
    if handler is None:
        return exception_pdu(function, ILLEGAL_FUNCTION)
    refused = access.refuses_function(function)
    if refused is not None:
        return exception_pdu(function, refused)
    try:
        return handler(pdu, memory, running, access, diag if diag is not None else Diagnostics())
    except RequestRefused as exc:
        return exception_pdu(function, exc.code)
    except Exception:  # the spec's "server device failure": answer 04, keep serving
        log.exception("Modbus request %s failed", pdu.hex())
        return exception_pdu(function, SERVER_DEVICE_FAILURE)


# ---- small checks ----


def _need_length(pdu: bytes, length: int) -> None:
    if len(pdu) != length:  # implied length wrong: spec, exception 03
        raise RequestRefused(ILLEGAL_DATA_VALUE)


def _u16(pdu: bytes, at: int) -> int:
    return (pdu[at] << 8) | pdu[at + 1]


def _check_quantity(function: int, quantity: int, maximum: int | None = None) -> None:
    low, high = _LIMITS[function]
    if not low <= quantity <= (high if maximum is None else maximum):
        raise RequestRefused(ILLEGAL_DATA_VALUE)


def _segments(
    table: Table, start: int, count: int, *, write: AccessPolicy | None
) -> list[tuple[Area, int, int]]:
    """Split [start, start+count) into (area, offset in area, n); 02 if any address is not
    mapped (or, for a write, given as its access policy, not writable)."""
    if write is not None:
        refused = write.refuses_write(table, start, count)
        if refused is not None:
            raise RequestRefused(refused)
    out: list[tuple[Area, int, int]] = []
    address, stop = start, start + count
    while address < stop:
        area = find_area(table, address)
        if area is None or (write is not None and not area.writable):
            raise RequestRefused(ILLEGAL_DATA_ADDRESS)
        n = min(stop, area.stop) - address
        out.append((area, address - area.start, n))
        address += n
    return out


def _word_array(memory: DeviceMemory, kind: str) -> array[int]:
    if kind == "CN":
        return memory.cn16  # only the 16-bit counters C0-C199 use Encoding.WORD
    return memory.word_table(kind)


# ---- bits ----


def _read_bits(memory: DeviceMemory, segs: list[tuple[Area, int, int]]) -> bytes:
    bits = bytearray()
    for area, offset, n in segs:
        first = area.first_index + offset
        bits += memory.bit_table(area.kind)[first : first + n]
    out = bytearray((len(bits) + 7) // 8)
    for i, bit in enumerate(bits):  # coil k is bit k % 8 of byte k // 8 (spec 6.1)
        if bit:
            out[i >> 3] |= 1 << (i & 7)
    return bytes(out)


def _write_bits(memory: DeviceMemory, segs: list[tuple[Area, int, int]], values: bytes) -> None:
    k = 0
    for area, offset, n in segs:
        table = memory.bit_table(area.kind)
        first = area.first_index + offset
        for i in range(n):
            table[first + i] = (values[k >> 3] >> (k & 7)) & 1
            k += 1


# ---- registers ----


def _read_registers(memory: DeviceMemory, segs: list[tuple[Area, int, int]]) -> bytes:
    words = array("H")
    for area, offset, n in segs:
        if area.encoding is Encoding.WORD:
            first = area.first_index + offset
            words += _word_array(memory, area.kind)[first : first + n]
        elif area.encoding is Encoding.DOUBLE_WORD:
            for o in range(offset, offset + n):
                value = memory.c32[area.first_index - C32_FIRST + o // 2] & 0xFFFFFFFF
                words.append((value >> (16 * (o & 1))) & 0xFFFF)
        else:
            bits = memory.bit_table(area.kind)
            for o in range(offset, offset + n):
                first = area.first_index + 16 * o
                word = 0
                for b, bit in enumerate(bits[first : first + 16]):
                    word |= bit << b
                words.append(word)
    if _SWAP:
        words.byteswap()
    return words.tobytes()


def _write_registers(memory: DeviceMemory, segs: list[tuple[Area, int, int]], data: bytes) -> None:
    words = array("H", data)
    if _SWAP:
        words.byteswap()
    k = 0
    for area, offset, n in segs:
        chunk = words[k : k + n]
        k += n
        if area.encoding is Encoding.WORD:
            first = area.first_index + offset
            _word_array(memory, area.kind)[first : first + n] = chunk
        elif area.encoding is Encoding.DOUBLE_WORD:
            for o, word in zip(range(offset, offset + n), chunk, strict=True):
                i = area.first_index - C32_FIRST + o // 2
                old = memory.c32[i] & 0xFFFFFFFF
                if o & 1:  # high word of the pair
                    memory.c32[i] = to_s32((word << 16) | (old & 0xFFFF))
                else:
                    memory.c32[i] = to_s32((old & 0xFFFF0000) | word)
        else:
            bits = memory.bit_table(area.kind)
            for o, word in zip(range(offset, offset + n), chunk, strict=True):
                first = area.first_index + 16 * o
                bits[first : first + 16] = bytes((word >> b) & 1 for b in range(16))


# ---- one handler per function code ----


_READ_TABLES = {
    0x01: (Table.COILS, _read_bits),
    0x02: (Table.DISCRETE_INPUTS, _read_bits),
    0x03: (Table.HOLDING_REGISTERS, _read_registers),
    0x04: (Table.INPUT_REGISTERS, _read_registers),
}


def _fc_read(
    pdu: bytes, memory: DeviceMemory, running: bool, access: AccessPolicy, diag: Diagnostics
) -> bytes:
    """FC 01/02 (bits) and 03/04 (registers): spec 6.1-6.4, same request layout."""
    _need_length(pdu, 5)
    start, quantity = _u16(pdu, 1), _u16(pdu, 3)
    _check_quantity(pdu[0], quantity)
    table, read = _READ_TABLES[pdu[0]]
    data = read(memory, _segments(table, start, quantity, write=None))
    return bytes((pdu[0], len(data))) + data


def _fc_write_coil(
    pdu: bytes, memory: DeviceMemory, running: bool, access: AccessPolicy, diag: Diagnostics
) -> bytes:
    _need_length(pdu, 5)
    value = _u16(pdu, 3)
    if value not in (0x0000, 0xFF00):  # spec 6.5: any other value is illegal (03)
        raise RequestRefused(ILLEGAL_DATA_VALUE)
    segs = _segments(Table.COILS, _u16(pdu, 1), 1, write=access)
    _write_bits(memory, segs, b"\x01" if value else b"\x00")
    return bytes(pdu)


def _fc_write_register(
    pdu: bytes, memory: DeviceMemory, running: bool, access: AccessPolicy, diag: Diagnostics
) -> bytes:
    _need_length(pdu, 5)
    segs = _segments(Table.HOLDING_REGISTERS, _u16(pdu, 1), 1, write=access)
    _write_registers(memory, segs, pdu[3:5])
    return bytes(pdu)


_WRITE_TABLES = {  # (table, writer, bits per item: byte count is quantity × bits, rounded up)
    0x0F: (Table.COILS, _write_bits, 1),
    0x10: (Table.HOLDING_REGISTERS, _write_registers, 16),
}


def _fc_write_multiple(
    pdu: bytes, memory: DeviceMemory, running: bool, access: AccessPolicy, diag: Diagnostics
) -> bytes:
    """FC 0F (coils) and 10 (registers): spec 6.11-6.12, same request layout; the reply
    echoes start address and quantity."""
    if len(pdu) < 6:
        raise RequestRefused(ILLEGAL_DATA_VALUE)
    start, quantity, byte_count = _u16(pdu, 1), _u16(pdu, 3), pdu[5]
    _check_quantity(pdu[0], quantity)
    table, write, bits = _WRITE_TABLES[pdu[0]]
    if byte_count != (quantity * bits + 7) // 8 or len(pdu) != 6 + byte_count:
        raise RequestRefused(ILLEGAL_DATA_VALUE)
    write(memory, _segments(table, start, quantity, write=access), pdu[6:])
    return bytes(pdu[:5])


_DIAG_SUBS = frozenset((0x00, 0x01, 0x02, 0x03, 0x04, *range(0x0A, 0x13)))  # manual (M)


def _fc_diagnostics(
    pdu: bytes, memory: DeviceMemory, running: bool, access: AccessPolicy, diag: Diagnostics
) -> bytes:
    """FC08 (spec 6.8): the sub-functions of the FX3U-485ADP-MB; others answer 01."""
    if len(pdu) < 3:
        raise RequestRefused(ILLEGAL_DATA_VALUE)
    sub = _u16(pdu, 1)
    if sub not in _DIAG_SUBS:
        raise RequestRefused(ILLEGAL_FUNCTION)
    if sub == 0x00:  # return query data: any data, echoed
        return bytes(pdu)
    _need_length(pdu, 5)
    data = _u16(pdu, 3)
    if sub == 0x01:  # restart communications (Diagnostics.serve restarts after the reply)
        if data not in (0x0000, 0xFF00):
            raise RequestRefused(ILLEGAL_DATA_VALUE)
        return bytes(pdu)
    if sub == 0x03:  # change ASCII input delimiter: CHAR 00
        if pdu[4] != 0:
            raise RequestRefused(ILLEGAL_DATA_VALUE)
        diag.ascii_delimiter = pdu[3]
        return bytes(pdu)
    if data != 0x0000:
        raise RequestRefused(ILLEGAL_DATA_VALUE)
    if sub == 0x04:  # listen-only (the server never answers it: Diagnostics.serve)
        diag.listen_only = True
        return bytes(pdu)
    if sub == 0x02:
        return bytes(pdu[:3]) + DIAGNOSTIC_REGISTER.to_bytes(2, "big")
    if sub == 0x0A:
        diag.clear_counters()
        return bytes(pdu)
    value = diag.counter(sub)
    assert value is not None
    return bytes(pdu[:3]) + value.to_bytes(2, "big")


def _fc_read_exception_status(
    pdu: bytes, memory: DeviceMemory, running: bool, access: AccessPolicy, diag: Diagnostics
) -> bytes:
    """FC07 (spec 6.7): eight status bits, here the error flags M8060-M8067 (R)."""
    _need_length(pdu, 1)
    m = memory.m
    status = sum(m[EXCEPTION_STATUS_FIRST_M + n] << n for n in range(8))
    return bytes((0x07, status))


def _fc_event_counter(
    pdu: bytes, memory: DeviceMemory, running: bool, access: AccessPolicy, diag: Diagnostics
) -> bytes:
    """FC0B (spec 6.9): status 0000 (never busy), then the event count."""
    _need_length(pdu, 1)
    return b"\x0b\x00\x00" + diag.event_count.to_bytes(2, "big")


def _fc_event_log(
    pdu: bytes, memory: DeviceMemory, running: bool, access: AccessPolicy, diag: Diagnostics
) -> bytes:
    """FC0C (spec 6.10): status, event count, message count, events most recent first."""
    _need_length(pdu, 1)
    events = bytes(diag.events)
    head = bytes((0x0C, 6 + len(events), 0, 0))
    return (
        head + diag.event_count.to_bytes(2, "big") + diag.bus_messages.to_bytes(2, "big") + events
    )


def _fc_report_slave_id(
    pdu: bytes, memory: DeviceMemory, running: bool, access: AccessPolicy, diag: Diagnostics
) -> bytes:
    _need_length(pdu, 1)
    return bytes((0x11, 2, SLAVE_ID, 0xFF if running else 0x00))


def _fc_mask_write(
    pdu: bytes, memory: DeviceMemory, running: bool, access: AccessPolicy, diag: Diagnostics
) -> bytes:
    _need_length(pdu, 7)
    segs = _segments(Table.HOLDING_REGISTERS, _u16(pdu, 1), 1, write=access)
    and_mask, or_mask = _u16(pdu, 3), _u16(pdu, 5)
    current = int.from_bytes(_read_registers(memory, segs), "big")
    # spec 6.16: Result = (Current AND And_Mask) OR (Or_Mask AND (NOT And_Mask))
    result = (current & and_mask) | (or_mask & ~and_mask & 0xFFFF)
    _write_registers(memory, segs, result.to_bytes(2, "big"))
    return bytes(pdu)


def _fc_read_write(
    pdu: bytes, memory: DeviceMemory, running: bool, access: AccessPolicy, diag: Diagnostics
) -> bytes:
    if len(pdu) < 10:
        raise RequestRefused(ILLEGAL_DATA_VALUE)
    read_start, read_qty = _u16(pdu, 1), _u16(pdu, 3)
    write_start, write_qty, byte_count = _u16(pdu, 5), _u16(pdu, 7), pdu[9]
    _check_quantity(0x17, read_qty)
    _check_quantity(0x17, write_qty, FC17_MAX_WRITE)
    if byte_count != 2 * write_qty or len(pdu) != 10 + byte_count:
        raise RequestRefused(ILLEGAL_DATA_VALUE)
    read_segs = _segments(Table.HOLDING_REGISTERS, read_start, read_qty, write=None)
    write_segs = _segments(Table.HOLDING_REGISTERS, write_start, write_qty, write=access)
    _write_registers(memory, write_segs, pdu[10:])  # spec 6.17: the write happens first
    data = _read_registers(memory, read_segs)
    return bytes((0x17, len(data))) + data


_HANDLERS = {
    0x01: _fc_read,
    0x02: _fc_read,
    0x03: _fc_read,
    0x04: _fc_read,
    0x05: _fc_write_coil,
    0x06: _fc_write_register,
    0x07: _fc_read_exception_status,
    0x08: _fc_diagnostics,
    0x0B: _fc_event_counter,
    0x0C: _fc_event_log,
    0x0F: _fc_write_multiple,
    0x10: _fc_write_multiple,
    0x11: _fc_report_slave_id,
    0x16: _fc_mask_write,
    0x17: _fc_read_write,
}
assert set(_HANDLERS) == {fn.code for fn in FUNCTIONS}, "modbus_map.FUNCTIONS and handlers differ"
