"""16-bit words and signed values (cellspec/devices.py): two's complement, pairs low word first.

Expected values by hand: 0x8000 is the most negative 16-bit value, 0xFFFF is -1; the pair
(low 0x0000, high 0x8000) is -2^31; -2 is 0xFFFFFFFE = (low 0xFFFE, high 0xFFFF).
"""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from cellspec.devices import s32_from_words, s32_to_words, to_s16, to_s32


def test_16_bit_values() -> None:
    assert [to_s16(v) for v in (0, 1, 0x7FFF, 0x8000, 0xFFFF, 0x1_0001, -1)] == [
        0,
        1,
        32767,
        -32768,
        -1,
        1,  # only the low 16 bits count
        -1,
    ]


def test_32_bit_values_and_pairs() -> None:
    assert to_s32(0x7FFF_FFFF) == 2**31 - 1 and to_s32(0x8000_0000) == -(2**31)
    assert to_s32(0xFFFF_FFFF) == -1 and to_s32(2**32 + 5) == 5
    assert s32_from_words(0x0000, 0x8000) == -(2**31)
    assert s32_from_words(0x86A0, 0x0001) == 100_000  # 0x186A0
    assert s32_to_words(-2) == (0xFFFE, 0xFFFF)
    assert s32_to_words(100_000) == (0x86A0, 0x0001)


@given(st.integers(-(2**31), 2**31 - 1))
def test_a_pair_round_trips(value: int) -> None:
    low, high = s32_to_words(value)
    assert 0 <= low <= 0xFFFF and 0 <= high <= 0xFFFF
    assert s32_from_words(low, high) == value
