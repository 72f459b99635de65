"""16-bit words and the signed values they carry: the one place of the two's-complement rules.

FX3U word devices and FX2N-1PG buffer memories hold unsigned 16-bit words; a signed value is
their two's complement, and a 32-bit value is a pair of words, low word first (FX family
manual; docs/il.md). The compiled scan writes the same rules as expressions into its source
(`(w ^ 0x8000) - 0x8000`, emulator/plc/compiler/expr.py): generated text, not a second helper.
"""

from __future__ import annotations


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
