"""The FX3U's device names and ranges: what "D8340" or "X010" means, on either side of a wire.

Both the emulator (IL operands, device memory, the cell's I/O assignment) and the HMI side (the
register contract, the FX3U Modbus assignment) name devices; they read the names and the ranges
from here so that one rule decides what a device is. Ranges follow docs/hardware.md#fx3u-devices
(tag M). Also the signed views of 16- and 32-bit words (two's complement, a 32-bit value a pair
low word first, as the FX3U stores them): the one place of those rules. The compiled scan writes
the same rules as expressions into its source (`(w ^ 0x8000) - 0x8000`,
emulator/plc/compiler/expr.py): generated text, not a second helper.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from cellspec.errors import DeviceError

# Device kinds. Bit kinds: X, Y, M, S, TS (timer contact), CS (counter contact).
# Word kinds: D, R, TN (timer current value), CN (counter current value; C200-C255 32-bit).
BIT_KINDS = ("X", "Y", "M", "S", "TS", "CS")
WORD_KINDS = ("D", "R", "TN", "CN")

X_COUNT = 256  # X0-X377 octal (docs/hardware.md#fx3u-devices, M)
Y_COUNT = 256  # Y0-Y377 octal
M_GENERAL_END = 7680  # M0-M7679
M_SPECIAL = range(8000, 8512)  # M8000-M8511
S_COUNT = 4096
T_COUNT = 512
C_COUNT = 256
C32_FIRST = 200  # C200-C255 are 32-bit (docs/hardware.md#fx3u-devices, M)
D_GENERAL_END = 8000  # D0-D7999
D_SPECIAL = range(8000, 8512)  # D8000-D8511
R_COUNT = 32768

_OCTAL_KINDS = ("X", "Y")


@dataclass(frozen=True, slots=True)
class DeviceRef:
    """One device, e.g. DeviceRef("X", 15) is X017 (X/Y indices are the octal number's value)."""

    kind: str
    index: int

    def __str__(self) -> str:
        return format_device(self.kind, self.index)


def format_device(kind: str, index: int) -> str:
    """Mitsubishi spelling: X017, Y010, M8000, D100, TS5, CN200."""
    if kind in _OCTAL_KINDS:
        return f"{kind}{index:03o}"
    return f"{kind}{index}"


_DEVICE_RE = re.compile(r"^(X|Y|M|S|T|C|D|R|TS|TN|CS|CN)(\d+)$")


def parse_device(text: str) -> DeviceRef:
    """Parse "X017", "M8000", "D100", "T5" (contact TS5 when used as a bit), "C200".

    Plain T and C parse as kinds "T" and "C"; the caller decides contact or value.
    Raises DeviceError naming the text and the rule it broke.
    """
    m = _DEVICE_RE.match(text.upper())
    if m is None:
        raise DeviceError(f"{text!r} is not a device name (expected e.g. X017, M100, D200)")
    kind, digits = m.group(1), m.group(2)
    if kind in _OCTAL_KINDS:
        if any(ch in "89" for ch in digits):
            raise DeviceError(f"{text!r}: {kind} devices are numbered in octal (no digits 8 or 9)")
        index = int(digits, 8)
    else:
        index = int(digits)
    ref = DeviceRef(kind, index)
    check_exists(ref.kind if kind not in ("T", "C") else kind + "S", index, text)
    return ref


def bit_exists(kind: str, index: int) -> bool:
    if index < 0:
        return False
    if kind == "X":
        return index < X_COUNT
    if kind == "Y":
        return index < Y_COUNT
    if kind == "M":
        return index < M_GENERAL_END or index in M_SPECIAL
    if kind == "S":
        return index < S_COUNT
    if kind == "TS":
        return index < T_COUNT
    if kind == "CS":
        return index < C_COUNT
    return False


def word_exists(kind: str, index: int) -> bool:
    if index < 0:
        return False
    if kind == "D":
        return index < D_GENERAL_END or index in D_SPECIAL
    if kind == "R":
        return index < R_COUNT
    if kind == "TN":
        return index < T_COUNT
    if kind == "CN":
        return index < C_COUNT
    return False


def check_exists(kind: str, index: int, text: str | None = None) -> None:
    ok = bit_exists(kind, index) if kind in BIT_KINDS else word_exists(kind, index)
    if not ok:
        name = text if text is not None else format_device(kind, index)
        raise DeviceError(f"{name}: no such device on the FX3U (see the device ranges)")


def to_s16(v: int) -> int:
    """The low 16 bits of `v` as a signed value (-32768..32767)."""
    v &= 0xFFFF
    return v - 0x10000 if v & 0x8000 else v


def to_s32(v: int) -> int:
    """The low 32 bits of `v` as a signed value (-2**31..2**31-1)."""
    v &= 0xFFFFFFFF
    return v - 0x100000000 if v & 0x80000000 else v


def s32_from_words(low: int, high: int) -> int:
    """The signed 32-bit value of a word pair (each word 0..0xFFFF), low word first."""
    return to_s32(low | (high << 16))


def s32_to_words(value: int) -> tuple[int, int]:
    """(low word, high word) of `value`'s 32-bit two's complement."""
    return value & 0xFFFF, (value >> 16) & 0xFFFF
