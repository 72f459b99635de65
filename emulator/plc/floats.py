"""The FX3U's binary floating point: a 32-bit IEEE-754 single in two words (low word first).

Every float instruction (DEADD ... DEZCP, FLT, INT) runs as one `FloatOp` call. It reads its
sources as singles, computes in Python's double precision and rounds the result once to the
nearest single (struct's "<f" packing, round half to even). For + − × ÷ and √ that is exactly
the single-precision result (a double holds more than 2·24 + 2 bits, so rounding the exact
double result again to single never differs from rounding the exact value once); for the
trigonometric functions it is the correctly rounded single of the double result (the FX3U
documents no accuracy for them). struct rather than numpy.float32: no numpy in the PLC core,
no warnings state, and the same bits.

Results out of range follow the FX3U's flags (R): |result| ≥ 2^128 stores ±max single and sets
the carry M8022; a non-zero result below the smallest normal single (2^-126) stores ±2^-126
and sets the borrow M8021; a zero result stores +0 and sets the zero flag M8020 (only the
four arithmetic operations, DSQR and INT write the flags). A source that is not a finite
number, a divisor of 0, √ of a negative and DASIN/DACOS outside −1..1 are operation errors
(code 6706): the destination is left alone.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any

from emulator.plc.devices import DeviceMemory
from emulator.plc.scan import VALUE_ERROR_CODE, OperationError

M_ZERO, M_BORROW, M_CARRY = 8020, 8021, 8022
_PACK_F, _UNPACK_F = struct.Struct("<f").pack, struct.Struct("<f").unpack
_PACK_I, _UNPACK_I = struct.Struct("<I").pack, struct.Struct("<I").unpack
MAX_BITS = 0x7F7FFFFF  # the largest finite single
MIN_NORMAL_BITS = 0x00800000  # 2^-126
_EXP = 0x7F800000


def f32_value(bits: int) -> float:
    """The float held by a 32-bit pattern."""
    return float(_UNPACK_F(_PACK_I(bits & 0xFFFFFFFF))[0])


def f32_bits(value: float) -> tuple[int, int]:
    """(bit pattern, flag) of `value` rounded to a single, with the FX3U's range rule:
    flag is M8020 (zero), M8021 (borrow: below 2^-126, stored as ±2^-126), M8022 (carry:
    beyond the largest single, stored as ±max) or 0."""
    sign = 0x80000000 if value < 0 else 0
    try:
        bits = int(_UNPACK_I(_PACK_F(value))[0])
    except OverflowError:
        return sign | MAX_BITS, M_CARRY
    if bits & _EXP == _EXP:  # ±inf
        return sign | MAX_BITS, M_CARRY
    if bits & 0x7FFFFFFF == 0:
        return (0, M_ZERO) if value == 0 else (sign | MIN_NORMAL_BITS, M_BORROW)
    if bits & _EXP == 0:  # subnormal
        return sign | MIN_NORMAL_BITS, M_BORROW
    return bits, 0


def _div(a: float, b: float) -> float | None:
    return None if b == 0 else a / b


def _sqrt(a: float) -> float | None:
    return None if a < 0 else math.sqrt(a)


def _asin(a: float) -> float | None:
    return math.asin(a) if -1.0 <= a <= 1.0 else None


def _acos(a: float) -> float | None:
    return math.acos(a) if -1.0 <= a <= 1.0 else None


_UNARY: dict[str, Callable[[float], float | None]] = {
    "SQR": _sqrt,
    "SIN": math.sin,
    "COS": math.cos,
    "TAN": math.tan,
    "ASIN": _asin,
    "ACOS": _acos,
    "ATAN": math.atan,
    "RAD": lambda a: a * (math.pi / 180.0),
    "DEG": lambda a: a * (180.0 / math.pi),
}
_BINARY: dict[str, Callable[[float, float], float | None]] = {
    "EADD": lambda a, b: a + b,
    "ESUB": lambda a, b: a - b,
    "EMUL": lambda a, b: a * b,
    "EDIV": _div,
}
FLAGGED = frozenset({"EADD", "ESUB", "EMUL", "EDIV", "SQR"})

Source = tuple[Any, int]  # (word table, index) or (None, float bit pattern of a constant)


class FloatOp:
    """One float instruction instance: `op()` executes it once (the scan calls it when the
    drive is ON, or on its rising edge for the P form)."""

    __slots__ = ("_dst", "_error", "_m", "_op", "_sources", "_wide")

    def __init__(
        self,
        op: str,
        sources: tuple[Source, ...],
        dst: tuple[Any, int],
        mem: DeviceMemory,
        error: OperationError,
        wide: bool,
    ) -> None:
        self._op = op
        self._sources = sources
        self._dst = dst
        self._m = mem.m
        self._error = error
        self._wide = wide

    def _read(self) -> list[float] | None:
        values = []
        for table, i in self._sources:
            bits = i if table is None else table[i] | (table[i + 1] << 16)
            v = f32_value(bits)
            if not math.isfinite(v):
                return None
            values.append(v)
        return values

    def __call__(self, arg: int = 0) -> int | None:
        """Execute once. FLT converts `arg` (the signed integer the scan read); INT returns
        the integer for the scan to store, or None (error or out of range: store nothing)."""
        op = self._op
        if op == "FLT":
            self._store(float(arg), flags=False)
            return None
        if op == "EMOV" and self._sources[0][0] is not None:
            table, i = self._sources[0]
            dt, j = self._dst
            dt[j], dt[j + 1] = table[i], table[i + 1]  # DEMOV copies the 32 bits as they are
            return None
        values = self._read()
        if values is None:
            self._error(VALUE_ERROR_CODE)
            return None
        if op == "INT":
            return self._to_int(values[0])
        if op in ("ECMP", "EZCP"):
            t, j = self._dst
            if op == "ECMP":
                a, b = values
                t[j], t[j + 1], t[j + 2] = a > b, a == b, a < b
            else:
                lo, hi, s = values
                hi = max(hi, lo)  # s1 > s2: s2 is taken as s1 (R)
                t[j], t[j + 1], t[j + 2] = s < lo, lo <= s <= hi, s > hi
            return None
        if op == "EMOV":
            result: float | None = values[0]
        elif op in _BINARY:
            result = _BINARY[op](values[0], values[1])
        else:
            result = _UNARY[op](values[0])
        if result is None:
            self._error(VALUE_ERROR_CODE)
            return None
        self._store(result, flags=op in FLAGGED)
        return None

    def _store(self, value: float, *, flags: bool) -> None:
        bits, flag = f32_bits(value)
        t, j = self._dst
        t[j] = bits & 0xFFFF
        t[j + 1] = bits >> 16
        if flags:
            m = self._m
            m[M_ZERO] = flag == M_ZERO
            m[M_BORROW] = flag == M_BORROW
            m[M_CARRY] = flag == M_CARRY

    def _to_int(self, value: float) -> int | None:
        """INT/DINT: the fraction is discarded (toward zero, R). Out of range: carry M8022 ON
        and the destination unchanged (R); a fraction that leaves 0: borrow M8021 ON."""
        n = math.trunc(value)
        hi = 2147483647 if self._wide else 32767
        m = self._m
        m[M_ZERO] = n == 0
        m[M_BORROW] = n == 0 and value != 0
        carry = not -hi - 1 <= n <= hi
        m[M_CARRY] = carry
        return None if carry else n


def make_float_op(args: dict[str, Any], mem: DeviceMemory, error: OperationError) -> FloatOp:
    """Bind a float instruction's operands (kinds and indices from the compiler) to memory."""
    sources: list[Source] = []
    for kind, value in args["sources"]:
        if kind == "E":
            sources.append((None, value))
        elif kind == "K":
            sources.append((None, f32_bits(float(value))[0]))  # K/H: converted to float at load
        else:
            sources.append((mem.word_table(kind), value))
    dkind, dindex = args["dst"]
    if dkind is None:  # INT: the scan stores the result
        dst_table: Any = None
    elif dkind in ("Y", "M", "S"):
        dst_table = mem.bit_table(dkind)
    else:
        dst_table = mem.word_table(dkind)
    return FloatOp(args["op"], tuple(sources), (dst_table, dindex), mem, error, args["wide"])
