"""Run-time pieces the compiled scan function calls: per-program state and the helpers for
instructions that talk to other devices (FROM/TO, the positioning instructions).

Everything that decides the run-time error policy lives here: an instruction that cannot
complete (no unit at that number, a unit refusing a BFM access, no positioning port) is
skipped, and the operation error is recorded as the FX3U records it: M8067 ON, D8067 = error
code (one per cause, below), D8069 = the instruction's step number, M8004/D8004.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from cellspec.devices import DeviceRef
from cellspec.errors import PalletizerError, StateError
from emulator.plc.devices import DeviceMemory
from emulator.plc.ports import PositioningPort, PositioningRequest, SpecialUnit

# FX3U operation error codes (programming manual, error code list; R: recalled, one table).
# 6705: an operand names a device the instruction cannot use (no unit at that number, no
# positioning port); 6706: an operand's value is out of range (division by zero, the square
# root of a negative, DASIN/DACOS outside -1..1, a float source that is not a finite number);
# 6708: a FROM/TO the special unit refused.
OPERATION_ERROR_CODE = 6705
VALUE_ERROR_CODE = 6706
FROM_TO_ERROR_CODE = 6708
M_OPERATION_ERROR = 8067
D_OPERATION_ERROR_CODE = 8067
D_OPERATION_ERROR_LINE = 8069  # the step number of the failing instruction (il.steps_of)
M_ERROR_OCCURRED = 8004  # ON while any of M8060-M8067 is ON
D_ERROR_NUMBER = 8004  # the number of that error M (8067 here)
M_COMPLETE = 8029  # instruction execution complete
M_ABNORMAL = 8329  # instruction execution abnormal end

TIMER_COUNT = 512

# Digit-designated operands (K4M0...) pack bit bytes with bytes.translate + int(..., 2):
# BITS_TO_DIGITS maps a bit byte to an ASCII binary digit (any non-zero byte counts as ON),
# DIGITS_TO_BITS maps b"0"/b"1" back to 0/1 bytes.
BITS_TO_DIGITS = b"0" + b"1" * 255
DIGITS_TO_BITS = bytes.maketrans(b"01", b"\x00\x01")


def pack_bits(table: bytearray, head: int, count: int) -> int:
    """The unsigned value of `count` bit bytes from `head` (head = bit 0)."""
    return int(table[head : head + count][::-1].translate(BITS_TO_DIGITS), 2)


# BYTE_TO_BITS[b] = the 8 bit bytes of b, bit 0 first (unpack_bits: a look-up per byte is
# about twice as fast as formatting the value in binary; FROM K4M... runs every scan).
BYTE_TO_BITS = tuple(bytes((b >> i) & 1 for i in range(8)) for b in range(256))


def unpack_bits(table: bytearray, head: int, count: int, value: int) -> None:
    """Store the low `count` bits of `value` into the bit bytes from `head` (head = bit 0)."""
    v = value & ((1 << count) - 1)
    bb = BYTE_TO_BITS
    if count <= 8:
        bits = bb[v]
    elif count <= 16:
        bits = bb[v & 0xFF] + bb[v >> 8]
    else:
        bits = b"".join([bb[byte] for byte in v.to_bytes((count + 7) >> 3, "little")])
    table[head : head + count] = bits[:count] if count & 7 else bits


@dataclass(slots=True)
class ScanState:
    """Scan-to-scan memory that is not device memory: edge memories (one per LDP/LDF/ANDP/...,
    PLS/PLF, P-suffixed instruction and counter coil), timers' sub-resolution remainders in ns,
    timers' "coil was ON at the previous execution" flags, and one bit per positioning
    instruction, `positioning_idle`: 1 = its last port call was not energized, so a call that
    is not energized either is skipped (the `PositioningPort` rule); 0 = the next call goes to
    the port. Cleared at reset, so the first scan after it asks the port about every one."""

    edges: bytearray = field(default_factory=bytearray)
    timer_frac_ns: list[int] = field(default_factory=lambda: [0] * TIMER_COUNT)
    timer_running: bytearray = field(default_factory=lambda: bytearray(TIMER_COUNT))
    positioning_idle: bytearray = field(default_factory=bytearray)

    def reset(self) -> None:
        """STOP->RUN and power-on: edge memories and timer run flags start cleared (so an LDP
        on a device already ON fires in the first scan, as `LDP M8000` does on the FX3U)."""
        self.edges[:] = bytes(len(self.edges))
        self.timer_running[:] = bytes(TIMER_COUNT)
        self.positioning_idle[:] = bytes(len(self.positioning_idle))

    def snapshot(self) -> dict[str, Any]:
        """Plain, JSON-ready data (the byte tables as hex strings)."""
        return {
            "edges": self.edges.hex(),
            "timer_frac_ns": list(self.timer_frac_ns),
            "timer_running": self.timer_running.hex(),
            "positioning_idle": self.positioning_idle.hex(),
        }

    def restore(self, snap: Mapping[str, Any]) -> None:
        """Return to a snapshot(); StateError (nothing changed) if it does not fit. A snapshot
        without `positioning_idle` (written before it existed) restores it cleared: the next
        scan asks the port about every positioning instruction, which is always correct."""
        try:
            edges = bytes.fromhex(snap["edges"])
            running = bytes.fromhex(snap["timer_running"])
            frac = snap["timer_frac_ns"]
            idle_hex = snap.get("positioning_idle")
            idle = (
                bytes(len(self.positioning_idle)) if idle_hex is None else bytes.fromhex(idle_hex)
            )
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise StateError(f"scan state snapshot is malformed ({err!r})") from None
        if len(edges) != len(self.edges):
            raise StateError(
                f"scan state snapshot: {len(edges)} edge memories, the loaded program has "
                f"{len(self.edges)}"
            )
        if len(idle) != len(self.positioning_idle) or any(b > 1 for b in idle):
            raise StateError(
                f"scan state snapshot: positioning_idle must be {len(self.positioning_idle)} "
                "bits (0 or 1), one per positioning instruction of the loaded program"
            )
        if len(running) != TIMER_COUNT or not (
            isinstance(frac, list)
            and len(frac) == TIMER_COUNT
            and all(type(v) is int and v >= 0 for v in frac)
        ):
            raise StateError(f"scan state snapshot: timers must be {TIMER_COUNT} entries")
        self.edges[:] = edges
        self.timer_frac_ns[:] = frac
        self.timer_running[:] = running
        self.positioning_idle[:] = idle


class OperationError:
    """Records a run-time operation error for one instruction (see the module docstring):
    M8067 and M8004 ON, D8067 = the cause's code, D8069 = the instruction's step, D8004 = 8067."""

    __slots__ = ("_mem", "_step")

    def __init__(self, mem: DeviceMemory, step: int) -> None:
        self._mem = mem
        self._step = step

    def __call__(self, code: int = OPERATION_ERROR_CODE) -> None:
        m, d = self._mem.m, self._mem.d
        m[M_OPERATION_ERROR] = 1
        m[M_ERROR_OCCURRED] = 1
        d[D_OPERATION_ERROR_CODE] = code
        d[D_OPERATION_ERROR_LINE] = self._step & 0xFFFF
        d[D_ERROR_NUMBER] = M_OPERATION_ERROR


class UnitTransfer:
    """FROM/TO (and DFROM/DTO): move `count` words (pairs when wide, low word first) between
    a unit's BFMs starting at the given BFM number and device memory.

    With `digits` = n > 0 the device side is KnX/KnY/KnM/KnS from bit `first` of the bit
    table: transfer k uses the k-th group of 4n bits; FROM stores each value's low 4n bits,
    TO sends the 4n bits zero-extended to 16 (32) bits."""

    __slots__ = (
        "_count",
        "_digits",
        "_error",
        "_first",
        "_last_bfm",
        "_read",
        "_table",
        "_unit",
        "_units",
        "_wide",
        "_words",
    )

    def __init__(
        self,
        *,
        units: Mapping[int, SpecialUnit],
        unit: int,
        read: bool,
        table: Any,
        first: int,
        count: int,
        wide: bool,
        error: OperationError,
        digits: int = 0,
    ) -> None:
        self._units = units
        self._unit = unit
        self._read = read
        self._table = table  # the D or R word array (None for a constant TO source)
        self._first = first
        self._count = count
        self._wide = wide
        self._digits = digits
        self._error = error
        self._words = count * (2 if wide else 1)
        self._last_bfm = 32768 - self._words  # the last BFM number the words fit from (#32767)

    def __call__(self, bfm: int, const: int | None = None) -> None:
        unit = self._units.get(self._unit)
        if unit is None or not 0 <= bfm <= self._last_bfm:
            self._error()
            return
        try:
            if self._digits:
                if self._read and self._words == 1:  # FROM K4M...: one word, nothing ahead
                    unpack_bits(
                        self._table, self._first, 4 * self._digits, unit.read_bfm(bfm) & 0xFFFF
                    )
                else:
                    self._transfer_bits(unit, bfm)
            elif self._read:
                table, first = self._table, self._first
                if self._words == 1:
                    table[first] = unit.read_bfm(bfm) & 0xFFFF
                elif self._words == 2:  # DFROM of one value (a 32-bit current address)
                    table[first] = unit.read_bfm(bfm) & 0xFFFF
                    table[first + 1] = unit.read_bfm(bfm + 1) & 0xFFFF
                else:
                    for k in range(self._words):
                        table[first + k] = unit.read_bfm(bfm + k) & 0xFFFF
            elif const is not None:
                unit.write_bfm(bfm, const & 0xFFFF)
                if self._wide:
                    unit.write_bfm(bfm + 1, (const >> 16) & 0xFFFF)
            elif self._words == 1:
                unit.write_bfm(bfm, int(self._table[self._first]))
            else:
                for k in range(self._words):
                    unit.write_bfm(bfm + k, int(self._table[self._first + k]))
        except PalletizerError:
            self._error(FROM_TO_ERROR_CODE)

    def _transfer_bits(self, unit: SpecialUnit, bfm: int) -> None:
        nbits = 4 * self._digits
        step = 2 if self._wide else 1
        table, first, count, wide = self._table, self._first, self._count, self._wide
        if self._read:
            # read every BFM first: a unit refusing one leaves the bit devices untouched
            words = [unit.read_bfm(bfm + k) & 0xFFFF for k in range(count * step)]
            if wide:  # pairs, low word first
                values = [words[2 * k] | (words[2 * k + 1] << 16) for k in range(count)]
            else:
                values = words
            for k in range(count):
                unpack_bits(table, first + k * nbits, nbits, values[k])
            return
        for k in range(count):
            v = pack_bits(table, first + k * nbits, nbits)
            unit.write_bfm(bfm + k * step, v & 0xFFFF)
            if wide:
                unit.write_bfm(bfm + k * 2 + 1, v >> 16)


class PositioningCall:
    """One positioning instruction: passes each call to the port and writes the results back.

    After a call that reached a port it keeps the instruction's bit in the scan state
    (`ScanState.positioning_idle[slot]`): 1 if the call was not energized. The compiled scan
    tests that bit (compiler_ops._emit_positioning): a call that is not energized, after one
    that was not either, is not made, and the scan writes the "nothing" result (M8029 = M8329
    = 0) itself. That is the port's own answer then (the `PositioningPort` rule), so nothing
    changes but the time taken: most positioning instructions are idle most scans. Without a
    port the bit stays 0 and every call comes here."""

    __slots__ = (
        "_channel",
        "_dir_index",
        "_dir_table",
        "_dog",
        "_error",
        "_idle",
        "_key",
        "_last",
        "_m",
        "_name",
        "_port",
        "_slot",
        "_zero",
    )

    def __init__(
        self,
        *,
        port: PositioningPort | None,
        key: int,
        name: str,
        channel: int,
        mem: DeviceMemory,
        dir_table: bytearray | None,
        dir_index: int,
        dog: DeviceRef | None,
        zero: DeviceRef | None,
        error: OperationError,
        idle: bytearray,
        slot: int,
    ) -> None:
        self._port = port
        self._key = key
        self._name = name
        self._channel = channel
        self._m = mem.m
        self._dir_table = dir_table
        self._dir_index = dir_index
        self._dog = dog
        self._zero = zero
        self._error = error
        self._idle = idle  # ScanState.positioning_idle (used by reference, never replaced)
        self._slot = slot
        self._last: PositioningRequest | None = None

    def __call__(self, energized: int, frequency_hz: int = 0, pulses: int = 0) -> None:
        port = self._port
        if port is None:
            self._m[M_COMPLETE] = 0
            if energized:
                self._error()
            return
        req = self._last
        if req is None or req.frequency_hz != frequency_hz or req.pulses != pulses:
            req = PositioningRequest(
                self._name, self._channel, frequency_hz, pulses, self._dog, self._zero
            )
            self._last = req
        res = port.execute(self._key, req, bool(energized))
        m = self._m
        m[M_COMPLETE] = 1 if res.complete else 0
        m[M_ABNORMAL] = 1 if res.abnormal else 0
        if res.direction is not None and self._dir_table is not None:
            self._dir_table[self._dir_index] = 1 if res.direction else 0
        self._idle[self._slot] = 0 if energized else 1
