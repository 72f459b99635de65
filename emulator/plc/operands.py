"""FX3U operand rules of the IL dialect (docs/il.md is their prose form).

`resolve_operand` turns one operand token into an `Operand` for a role of the instruction
table (instructions.py) or raises `OperandError` with the reason.

Operand rules follow the FX3U programming manual's operand tables, narrowed to the devices
this emulator has (no U\\G direct BFM). Digit-designated bit devices (KnX, KnY, KnM, KnS: n
groups of 4 consecutive bits read or written as one number) are allowed in the word operands of
the instructions whose Spec says `digits=True`; index registers (V0-V7, Z0-Z7, D100Z0) in those
whose Spec says `indexed=True`.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass

from cellspec.devices import (
    C32_FIRST,
    M_GENERAL_END,
    M_SPECIAL,
    S_COUNT,
    X_COUNT,
    Y_COUNT,
    bit_exists,
    format_device,
    parse_device,
    word_exists,
)
from cellspec.errors import DeviceError


class OperandError(Exception):
    """One operand broke a rule; the parser adds file, line and the operand's column."""


@dataclass(frozen=True, slots=True)
class Operand:
    """A resolved operand. kind "K" is a constant (value = its signed value); kinds "KX",
    "KY", "KM", "KS" are digit-designated bits (K4M0: value = the head device's index, `digits`
    = n, covering 4n bits from the head, head = bit 0); any other kind is a device kind of
    devices.py (X, Y, M, S, TS, CS, D, R, TN, CN) with value = its index."""

    text: str
    column: int
    kind: str
    value: int
    digits: int = 0  # n of KnX/KnY/KnM/KnS; 0 for every other operand
    index_reg: int = 0  # D100Z0: the D address of the index register (Z0 = D8028); 0 = none

    @property
    def is_const(self) -> bool:
        return self.kind == "K"

    @property
    def is_digits(self) -> bool:
        return self.digits > 0

    @property
    def bit_kind(self) -> str:
        """The bit device kind of a digit-designated operand ("M" for K4M0)."""
        return self.kind[1:]

    @property
    def bit_count(self) -> int:
        return 4 * self.digits


def index_register_d(letter: str, n: int) -> int:
    """The special D register holding an index register (R: FX3U, Z0 = D8028, V0 = D8029,
    Z1-Z7 / V1-V7 = D8182-D8195 in Zn, Vn pairs, so Vn is Zn's high word in 32 bits)."""
    if n == 0:
        return 8028 if letter == "Z" else 8029
    return 8180 + 2 * n + (0 if letter == "Z" else 1)


_K_RE = re.compile(r"^K(-?\d+)$")
_H_RE = re.compile(r"^H([0-9A-F]+)$")
_KN_RE = re.compile(r"^K(\d+)([XYMS])(\d+)$")
KN_MAX_DIGITS = 8  # K1-K8: up to 32 bits (FX3U programming manual, digit designation)
KN_MAX_DIGITS_16 = 4  # a 16-bit instruction handles K1-K4 (16 bits)

# DSZR's zero-phase signal is taken as an interrupt: X000-X007 only
# (docs/hardware.md#positioning-instructions, R).
ZERO_INPUT_LAST = 0o7

_BIT_ROLES: dict[str, tuple[str, ...]] = {
    "bit_in": ("X", "Y", "M", "S", "T", "C"),
    "bit_out": ("Y", "M", "S", "T", "C"),
    "bit_set": ("Y", "M", "S"),
    "bit_pls": ("Y", "M"),
    "bit3": ("Y", "M", "S"),
    "dog": ("X", "Y", "M", "S"),
    "zero": ("X",),
    "dir": ("Y", "M"),
    "pulse_y": ("Y",),
    "bit_sft": ("X", "Y", "M", "S"),
    "state": ("S",),
}
_ROLE_WORDS: dict[str, str] = {
    "bit_in": "a bit device (X, Y, M, S, T, C)",
    "bit_out": "an output bit (Y, M, S, T, C)",
    "bit_set": "a bit device Y, M or S",
    "bit_pls": "a bit device Y or M",
    "bit3": "a bit device Y, M or S (three consecutive)",
    "dog": "a bit device X, Y, M or S",
    "zero": "an interrupt input X000-X007",
    "dir": "a direction bit Y or M",
    "pulse_y": "a pulse output Y000, Y001 or Y002",
    "src": "a constant (K, H) or word device (D, R, T, C)",
    "dst": "a word device (D, R, T, C)",
    "rst": "a device Y, M, S, T, C, D or R",
    "zrst": "a device Y, M, S, T, C, D or R",
    "unit": "a unit number constant K0-K7",
    "bfm": "a BFM number (K/H constant 0-32767, or D, R)",
    "count": "a transfer count constant (K, H)",
    "preset": "a preset (K constant or D, R)",
    "dst2": "a D or R pair (the result takes two words)",
    "run": "the head of a word run (D, R or T)",
    "n": "a count constant (K, H)",
    "bit_sft": "a bit device X, Y, M or S",
    "fsrc": "a float source (E constant, K/H constant or a D/R pair)",
    "fdst": "a D or R pair (a 32-bit float)",
    "label": "a pointer P0-P4095",
    "state": "a state S0-S4095",
}
LABEL_COUNT = 4096  # P0-P4095 (FX3U)


_CONST_LIMITS = {"unit": (0, 7), "bfm": (0, 32767), "count": (1, 32767), "n": (1, 1024)}
_E_RE = re.compile(r"^E([-+]?(\d+\.?\d*|\.\d+)(E[-+]?\d+)?)$")
_P_RE = re.compile(r"^P(\d+)$")
_VZ_RE = re.compile(r"^([VZ])([0-7])$")
_INDEXED_RE = re.compile(r"^([DR]\d+)([VZ])([0-7])$")
FLOAT_MAX = 3.4028234663852886e38  # the largest finite IEEE single


def float32_bits(value: float) -> int:
    """The IEEE-754 single bit pattern (unsigned) of `value`, rounded to nearest even."""
    return int(struct.unpack("<I", struct.pack("<f", value))[0])


def role_words(role: str) -> str:
    return _ROLE_WORDS[role]


def parse_constant(text: str, wide: bool) -> int | None:
    """K (decimal) or H (hex) constant as a signed value of the operation width, or None if the
    text is not a constant. Raises OperandError if it does not fit the width."""
    t = text.upper()
    m = _K_RE.match(t)
    bits = 32 if wide else 16
    if m:
        v = int(m.group(1))
        lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
        if not lo <= v <= hi:
            raise OperandError(f"{text!r}: K constant outside the {bits}-bit range {lo}..{hi}")
        return v
    m = _H_RE.match(t)
    if m:
        v = int(m.group(1), 16)
        if v >= 1 << bits:
            raise OperandError(f"{text!r}: H constant wider than {bits} bits")
        return v - (1 << bits) if v >= 1 << (bits - 1) else v
    return None


def resolve_operand(
    text: str,
    column: int,
    role: str,
    wide: bool,
    *,
    digits_ok: bool = False,
    indexed_ok: bool = False,
) -> Operand:
    """Check one operand against its role and the operation width (wide = 32-bit).
    `digits_ok`: the instruction accepts KnX/KnY/KnM/KnS in its src/dst operands;
    `indexed_ok`: its D/R operands may be indexed (D100Z0)."""
    upper = text.upper()
    vz = _VZ_RE.match(upper)
    if vz is not None:
        if role not in ("src", "dst"):
            raise OperandError(f"{text!r}: an index register is a word operand only")
        if wide and vz.group(1) == "V":
            raise OperandError(
                f"{text!r}: 32-bit operations name Z{vz.group(2)} (V: its high word)"
            )
        return Operand(text, column, "D", index_register_d(vz.group(1), int(vz.group(2))))
    ix = _INDEXED_RE.match(upper)
    if ix is not None:
        if not indexed_ok or role not in ("src", "dst", "dst2", "run"):
            raise OperandError(f"{text!r}: an indexed device is not allowed here")
        head = resolve_operand(ix.group(1), column, role, wide)
        reg = index_register_d(ix.group(2), int(ix.group(3)))
        return Operand(text, column, head.kind, head.value, index_reg=reg)
    kn = _KN_RE.match(upper)
    if kn is not None:
        return _resolve_digits(text, column, role, wide, digits_ok, kn)
    if role == "label":
        pm = _P_RE.match(upper)
        if pm is None or int(pm.group(1)) >= LABEL_COUNT:
            raise OperandError(f"{text!r}: expected {role_words(role)}")
        return Operand(text, column, "P", int(pm.group(1)))
    em = _E_RE.match(upper)
    if em is not None:
        if role != "fsrc":
            raise OperandError(f"{text!r}: a float constant is only allowed in float instructions")
        v = float(em.group(1))
        if abs(v) > FLOAT_MAX:
            raise OperandError(f"{text!r}: outside the single-precision range ±{FLOAT_MAX:.7g}")
        return Operand(text, column, "E", float32_bits(v))
    if role in ("fsrc", "fdst", "dst2"):
        return _resolve_pair(text, column, role, wide)
    if upper[:1] in ("V", "Z"):
        raise OperandError(f"{text!r}: index registers are V0-V7 and Z0-Z7 (D100Z0 indexes D)")
    if upper.startswith("U"):
        raise OperandError(f"{text!r}: U\\G devices are not supported")
    if upper[:2] in ("TS", "TN", "CS", "CN"):
        raise OperandError(f"{text!r}: write timers and counters as T<n> and C<n> in IL")
    narrow = role in ("unit", "bfm", "count")  # 16-bit even in DFROM/DTO
    const = parse_constant(text, wide and not narrow) if upper[:1] in ("K", "H") else None
    if const is not None:
        if role in _CONST_LIMITS:
            lo, hi = _CONST_LIMITS[role]
            if not lo <= const <= hi:
                raise OperandError(f"{text!r}: {role_words(role)}; {const} is outside {lo}..{hi}")
        if role in ("src", "preset", "count", "unit", "bfm", "n"):
            return Operand(text, column, "K", const)
        raise OperandError(f"{text!r} is a constant; expected {role_words(role)}")
    try:
        ref = parse_device(text)
    except DeviceError as exc:
        raise OperandError(str(exc)) from None
    kind, index = ref.kind, ref.index
    if role in _BIT_ROLES:
        if kind not in _BIT_ROLES[role]:
            raise OperandError(f"{text!r}: {kind} is not allowed here; expected {role_words(role)}")
        if role == "pulse_y" and index > 2:
            raise OperandError(f"{text!r}: pulse output must be Y000, Y001 or Y002")
        if role == "zero" and index > ZERO_INPUT_LAST:
            raise OperandError(
                f"{text!r}: the zero-phase signal must be an interrupt input X000-X007 "
                "(docs/hardware.md#positioning-instructions)"
            )
        if role == "bit3" and not _bit_run_exists(kind, index, 3):
            raise OperandError(f"{text!r}: needs three consecutive devices {text}..+2")
        kind = {"T": "TS", "C": "CS"}.get(kind, kind)
        return Operand(text, column, kind, index)
    if role in ("rst", "zrst"):
        if kind == "X":
            raise OperandError(f"{text!r}: X inputs cannot be reset; expected {role_words(role)}")
        kind = {"T": "TS", "C": "CS"}.get(kind, kind)
        return Operand(text, column, kind, index)
    if role == "run":
        if kind not in ("D", "R", "T"):
            raise OperandError(f"{text!r}: {kind} is not allowed here; expected {role_words(role)}")
        return Operand(text, column, "TN" if kind == "T" else kind, index)
    if role in ("unit", "count", "n"):
        raise OperandError(f"{text!r}: expected {role_words(role)}")
    if role in ("src", "dst", "preset", "bfm"):
        if role == "bfm" and kind not in ("D", "R"):
            raise OperandError(f"{text!r}: expected {role_words(role)}")
        if kind not in ("D", "R", "T", "C"):
            raise OperandError(
                f"{text!r}: {kind} is not a word device; expected {role_words(role)}"
            )
        if kind == "T":
            if wide:
                raise OperandError(
                    f"{text!r}: timers are 16-bit; not allowed in a 32-bit operation"
                )
            return Operand(text, column, "TN", index)
        if kind == "C":
            if wide and index < C32_FIRST:
                raise OperandError(
                    f"{text!r}: C0-C199 are 16-bit; a 32-bit operation needs C200-C255"
                )
            if not wide and index >= C32_FIRST:
                raise OperandError(
                    f"{text!r}: C200-C255 are 32-bit; use the D form of the instruction"
                )
            return Operand(text, column, "CN", index)
        if wide and not word_exists(kind, index + 1):
            raise OperandError(
                f"{text!r}: a 32-bit operand needs {kind}{index} and {kind}{index + 1}"
            )
        return Operand(text, column, kind, index)
    raise OperandError(f"{text!r}: expected {role_words(role)}")


def _resolve_pair(text: str, column: int, role: str, wide: bool) -> Operand:
    """A float operand (E constant handled by the caller) or a multi-word result: D/R only,
    with every word of the run existing (2 words; 4 for DMUL/DDIV's result)."""
    upper = text.upper()
    if role == "fsrc" and upper[:1] in ("K", "H"):
        const = parse_constant(text, True)
        if const is not None:
            return Operand(text, column, "K", const)  # converted to float at load (FX3U)
    try:
        ref = parse_device(text)
    except DeviceError as exc:
        raise OperandError(str(exc)) from None
    if ref.kind not in ("D", "R"):
        raise OperandError(f"{text!r}: {ref.kind} is not allowed here; expected {role_words(role)}")
    words = 4 if role == "dst2" and wide else 2
    last = ref.index + words - 1
    if not word_exists(ref.kind, last) or (ref.kind == "D" and ref.index < 8000 <= last):
        raise OperandError(
            f"{text!r}: needs the {words} words {ref.kind}{ref.index}-{ref.kind}{last}"
        )
    return Operand(text, column, ref.kind, ref.index)


def _resolve_digits(
    text: str, column: int, role: str, wide: bool, digits_ok: bool, kn: re.Match[str]
) -> Operand:
    """KnX/KnY/KnM/KnS (FX3U programming manual, digit designation of bit devices)."""
    if not digits_ok or role not in ("src", "dst"):  # (MUL/DIV results are D/R: dst2)
        raise OperandError(
            f"{text!r}: a digit-designated bit device (KnX, KnY, KnM, KnS) is not allowed "
            f"here; expected {role_words(role)}"
        )
    n, kind = int(kn.group(1)), kn.group(2)
    if not 1 <= n <= KN_MAX_DIGITS:
        raise OperandError(f"{text!r}: digit count K{n} is outside K1-K{KN_MAX_DIGITS}")
    if n > KN_MAX_DIGITS_16 and not wide:
        raise OperandError(
            f"{text!r}: a 16-bit instruction takes K1-K{KN_MAX_DIGITS_16} "
            f"({4 * KN_MAX_DIGITS_16} bits); K{n} needs the 32-bit D form"
        )
    if role == "dst" and kind == "X":
        raise OperandError(f"{text!r}: X inputs cannot be a destination")
    try:
        head = parse_device(kind + kn.group(3))
    except DeviceError as exc:
        raise OperandError(f"{text!r}: head device {exc}") from None
    problem = bit_run_problem(kind, head.index, 4 * n)
    if problem is not None:
        raise OperandError(f"{text!r}: {problem}")
    return Operand(text, column, "K" + kind, head.index, digits=n)


_LAST_BIT = {"X": X_COUNT - 1, "Y": Y_COUNT - 1, "M": M_SPECIAL.stop - 1, "S": S_COUNT - 1}


def bit_run_problem(kind: str, head: int, count: int) -> str | None:
    """Why `count` consecutive bit devices from `head` are not all real devices, or None.
    X/Y indices are the octal numbers' values, so a run is consecutive in octal (X020-X037)."""
    last = head + count - 1
    first_name, last_name = format_device(kind, head), format_device(kind, last)
    span = f"{count} bits {first_name}-{last_name}"
    if kind == "M" and head < M_GENERAL_END <= last:
        gap = f"M{M_GENERAL_END}-M{M_SPECIAL.start - 1}"
        return f"{span} run into {gap}, which do not exist"
    if not (bit_exists(kind, head) and bit_exists(kind, last)):
        end = format_device(kind, _LAST_BIT[kind])
        return f"{span} run past {end}, the last {kind} device"
    return None


def _bit_run_exists(kind: str, index: int, n: int) -> bool:
    return bit_run_problem(kind, index, n) is None
