"""FX3U device memory: X/Y (octal), M, S, T, C, D, R and the special ranges.

Everything a program, the positioning unit or the Modbus face reads or writes lives here,
as plain arrays, so a snapshot is plain data. Word devices hold unsigned 16-bit values;
signed and 32-bit views (low word first, FX family manual) are helpers on top.

Ranges follow docs/hardware.md#fx3u-devices (tag M). The latched ranges are the defaults of
docs/hardware.md#fx3u-devices (tag S) and are configurable through `LatchRanges`.
"""

from __future__ import annotations

import sys
from array import array
from dataclasses import dataclass, field
from typing import Any

from cellspec.devices import (
    C32_FIRST,
    C_COUNT,
    R_COUNT,
    S_COUNT,
    T_COUNT,
    X_COUNT,
    Y_COUNT,
    check_exists,
    s32_from_words,
    s32_to_words,
    to_s16,
    to_s32,
)
from cellspec.errors import DeviceError, StateError


@dataclass(frozen=True, slots=True)
class LatchRanges:
    """Battery-backed ranges kept across a power cycle (docs/hardware.md#fx3u-devices, tag S;
    configurable).

    Each entry is a half-open (start, stop) index range. R is latched whole.
    """

    d: tuple[tuple[int, int], ...] = ((200, 8000),)  # D200-D511 (param) + D512-D7999 (fixed)
    m: tuple[tuple[int, int], ...] = ((500, 7680),)  # M500-M1023 (param) + M1024-M7679 (fixed)
    # S500-S899 (param) + S900-S999 (annunciators) + S1000-S4095 (fixed), as the FX3U ships
    s: tuple[tuple[int, int], ...] = ((500, 4096),)
    c: tuple[tuple[int, int], ...] = ((100, 200), (220, 235))  # C100-C199, C220-C234


def _bits(n: int) -> bytearray:
    return bytearray(n)


def _words(n: int) -> array[int]:
    return array("H", bytes(2 * n))


@dataclass(slots=True)
class DeviceMemory:
    """The FX3U's device memory. Bits are 0/1 bytes, words unsigned 16-bit.

    M and D are sized to their special ranges' ends (8512); indices 7680-7999 do not exist
    and are refused by the checked accessors. CN for C200-C255 holds 32-bit signed values in
    `c32`; `CN` words of those counters read as the low/high halves (Modbus maps them as two
    registers each).
    """

    x: bytearray = field(default_factory=lambda: _bits(X_COUNT))
    y: bytearray = field(default_factory=lambda: _bits(Y_COUNT))
    m: bytearray = field(default_factory=lambda: _bits(8512))
    s: bytearray = field(default_factory=lambda: _bits(S_COUNT))
    ts: bytearray = field(default_factory=lambda: _bits(T_COUNT))
    cs: bytearray = field(default_factory=lambda: _bits(C_COUNT))
    d: array[int] = field(default_factory=lambda: _words(8512))
    r: array[int] = field(default_factory=lambda: _words(R_COUNT))
    tn: array[int] = field(default_factory=lambda: _words(T_COUNT))
    cn16: array[int] = field(default_factory=lambda: _words(C32_FIRST))
    c32: list[int] = field(default_factory=lambda: [0] * (C_COUNT - C32_FIRST))
    latch: LatchRanges = field(default_factory=LatchRanges)

    # ---- raw tables by kind (for fast paths that have already checked the index) ----
    def bit_table(self, kind: str) -> bytearray:
        return {"X": self.x, "Y": self.y, "M": self.m, "S": self.s, "TS": self.ts, "CS": self.cs}[
            kind
        ]

    def word_table(self, kind: str) -> array[int]:
        if kind == "CN":
            raise DeviceError("CN has mixed 16/32-bit counters: use get_word/set_word")
        return {"D": self.d, "R": self.r, "TN": self.tn}[kind]

    # ---- checked single-device access ----
    def get_bit(self, kind: str, index: int) -> bool:
        check_exists(kind, index)
        return bool(self.bit_table(kind)[index])

    def set_bit(self, kind: str, index: int, value: bool) -> None:
        check_exists(kind, index)
        self.bit_table(kind)[index] = 1 if value else 0

    def get_word(self, kind: str, index: int) -> int:
        """Unsigned 16-bit view. For a 32-bit counter CNn this is its low word."""
        check_exists(kind, index)
        if kind == "CN":
            if index < C32_FIRST:
                return int(self.cn16[index])
            return self.c32[index - C32_FIRST] & 0xFFFF
        return int(self.word_table(kind)[index])

    def set_word(self, kind: str, index: int, value: int) -> None:
        """Store the low 16 bits of value (negative values in two's complement)."""
        check_exists(kind, index)
        v = value & 0xFFFF
        if kind == "CN":
            if index < C32_FIRST:
                self.cn16[index] = v
            else:
                old = self.c32[index - C32_FIRST] & 0xFFFF0000
                self.c32[index - C32_FIRST] = to_s32(old | v)
            return
        self.word_table(kind)[index] = v

    def get_s16(self, kind: str, index: int) -> int:
        return to_s16(self.get_word(kind, index))

    def get_s32(self, kind: str, index: int) -> int:
        """32-bit signed value of the pair (index = low word, index+1 = high word)."""
        if kind == "CN" and index >= C32_FIRST:
            check_exists(kind, index)
            return self.c32[index - C32_FIRST]
        return s32_from_words(self.get_word(kind, index), self.get_word(kind, index + 1))

    def set_s32(self, kind: str, index: int, value: int) -> None:
        if kind == "CN" and index >= C32_FIRST:
            check_exists(kind, index)
            self.c32[index - C32_FIRST] = to_s32(value)
            return
        check_exists(kind, index + 1)
        low, high = s32_to_words(value)
        self.set_word(kind, index, low)
        self.set_word(kind, index + 1, high)

    # ---- power cycle ----
    def clear_non_latched(self) -> None:
        """Clear what a power cut loses: general M/D/S/T/C, all of X and Y. Latched ranges stay.

        Special M and D are cleared too; the CPU re-initialises their defaults at power-on.
        """
        self.x[:] = _bits(X_COUNT)
        self.y[:] = _bits(Y_COUNT)
        _clear_outside(self.m, self.latch.m)
        _clear_outside(self.s, self.latch.s)
        _clear_outside_words(self.d, self.latch.d)
        self.ts[:] = _bits(T_COUNT)
        self.tn[:] = _words(T_COUNT)
        for i in range(C_COUNT):
            if not any(a <= i < b for a, b in self.latch.c):
                self.cs[i] = 0
                if i < C32_FIRST:
                    self.cn16[i] = 0
                else:
                    self.c32[i - C32_FIRST] = 0

    # ---- snapshot ----
    def snapshot(self) -> dict[str, Any]:
        """Plain, JSON-ready data: bit tables as hex strings of their 0/1 bytes, word tables
        as hex strings of their little-endian bytes, C200-C255 as a list of ints."""
        tables = self._bit_tables()
        out: dict[str, Any] = {name: tables[name].hex() for name in _BIT_NAMES}
        for name in _WORD_NAMES:
            out[name] = _le_bytes(getattr(self, name)).hex()
        out["c32"] = list(self.c32)
        return out

    def restore(self, snap: dict[str, Any]) -> None:
        """Return to a snapshot(). Every table is checked (present, a hex string of the right
        length, bits 0/1, counters 32-bit) before any is written: StateError naming the first
        bad one, and nothing changed."""
        tables = self._bit_tables()
        try:
            bits = {name: _decode(snap, name, len(tables[name])) for name in _BIT_NAMES}
            words = {n: _decode(snap, n, 2 * len(getattr(self, n))) for n in _WORD_NAMES}
            c32 = snap["c32"]
        except KeyError as err:
            raise StateError(f"device memory snapshot: no table {err}") from None
        for name, raw in bits.items():
            if raw.translate(None, b"\x00\x01"):
                raise StateError(f"device memory snapshot: table {name!r} has a bit not 0 or 1")
        if not (
            isinstance(c32, list)
            and len(c32) == len(self.c32)
            and all(type(v) is int and -(1 << 31) <= v < 1 << 31 for v in c32)
        ):
            raise StateError("device memory snapshot: 'c32' must be 56 ints of 32 bits")
        for name, raw in bits.items():
            tables[name][:] = raw
        for name, raw in words.items():
            table = array("H")
            table.frombytes(raw)
            if sys.byteorder != "little":
                table.byteswap()
            getattr(self, name)[:] = table
        self.c32[:] = c32

    def _bit_tables(self) -> dict[str, bytearray]:
        return {"x": self.x, "y": self.y, "m": self.m, "s": self.s, "ts": self.ts, "cs": self.cs}


_BIT_NAMES = ("x", "y", "m", "s", "ts", "cs")
_WORD_NAMES = ("d", "r", "tn", "cn16")


def _le_bytes(table: array[int]) -> bytes:
    """A word table's bytes, little-endian whatever the machine (a snapshot is portable)."""
    if sys.byteorder == "little":
        return table.tobytes()
    swapped = array("H", table)
    swapped.byteswap()
    return swapped.tobytes()


def _decode(snap: dict[str, Any], name: str, size: int) -> bytes:
    text = snap[name]
    try:
        raw = bytes.fromhex(text)
    except (TypeError, ValueError):
        raise StateError(f"device memory snapshot: table {name!r} is not a hex string") from None
    if len(raw) != size:
        raise StateError(f"device memory snapshot: table {name!r} has {len(raw)} bytes, not {size}")
    return raw


def _clear_outside(table: bytearray, keep: tuple[tuple[int, int], ...]) -> None:
    saved = [(a, bytes(table[a:b])) for a, b in keep]
    table[:] = bytes(len(table))
    for a, chunk in saved:
        table[a : a + len(chunk)] = chunk


def _clear_outside_words(table: array[int], keep: tuple[tuple[int, int], ...]) -> None:
    saved = [(a, table[a:b]) for a, b in keep]
    for i in range(len(table)):
        table[i] = 0
    for a, chunk in saved:
        table[a : a + len(chunk)] = chunk
