"""What the drive makes of its PP/NP lines under each PA13 form and logic, for both sources a
PLC can send: pulse + sign (FX3U Y0 + Y10: sign ON = forward) and forward/reverse pulse trains
(FX2N-1PG FP/RP). Each cell's expected motion is derived by hand below.

The script: 150 pulses forward in one 1 ms interval, then 40 pulses reverse in the next.
  pulse + sign source: (PP 150, NP rests ON) then (PP 40, NP rests OFF)
  FP/RP source:        (PP 150, NP idle)     then (PP idle, NP 40)
Lines rest OFF before. Positive logic counts OFF→ON edges, negative logic ON→OFF; a change
of rest level is an edge; a complete pulse has both edges, so it counts once in either logic.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.drive.mrj4a import MRJ4A, DriveParams
from emulator.signals import LineSignal
from tests.helpers.drive import servo_on

MS = 1_000_000
PULSE_SIGN = [
    (LineSignal(150, False), LineSignal(0, True)),
    (LineSignal(40, False), LineSignal(0, False)),
]
FP_RP = [
    (LineSignal(150, False), LineSignal(0, False)),
    (LineSignal(0, False), LineSignal(40, False)),
]

MATRIX = [
    # form 1 pulse + sign, positive: NP ON = forward. Correct pair: +150 − 40.
    (0x0001, PULSE_SIGN, 110),
    # FP/RP into it: NP stays OFF = reverse, so the forward train runs backwards (−150);
    # the reverse train arrives on the sign line, PP is idle: nothing (0).
    (0x0001, FP_RP, -150),
    # form 1, negative logic: the sign sense is inverted: −150 + 40.
    (0x0011, PULSE_SIGN, -110),
    # FP/RP into it: NP OFF = forward now (+150); the reverse train is still lost (0).
    (0x0011, FP_RP, 150),
    # form 0 FP/RP, positive: PP pulses all forward (150 + 40); the sign's OFF→ON edge is
    # counted as one reverse pulse, its ON→OFF edge is not: 190 − 1.
    (0x0000, PULSE_SIGN, 189),
    (0x0000, FP_RP, 110),  # the correct pair
    # form 0, negative: the ON→OFF edge counts instead, still one stray reverse: 190 − 1.
    (0x0010, PULSE_SIGN, 189),
    (0x0010, FP_RP, 110),  # complete pulses count once in either logic
    # form 2 A/B ×4: pulses on one channel with the other steady dither (+1 −1 each); the
    # sign line's two edges with A steady are −1 then +1: no net motion.
    (0x0002, PULSE_SIGN, 0),
    (0x0002, FP_RP, 0),
    (0x0012, PULSE_SIGN, 0),
    (0x0012, FP_RP, 0),
]


def _drive(pa13: int) -> MRJ4A:
    """A drive with RD on (the wait counts nothing: the lines rest at their initial OFF)."""
    return servo_on(MRJ4A(DriveParams(pa13=pa13, pa05=10000)))


@pytest.mark.parametrize(("pa13", "script", "expected"), MATRIX)
def test_decoding_matrix(
    pa13: int, script: list[tuple[LineSignal, LineSignal]], expected: int
) -> None:
    d = _drive(pa13)
    for pp, np in script:
        d.advance(MS, pp, np)
    assert d.monitor().cumulative_command_pls == expected
    assert d.command_position_enc == expected * 4_194_304 // 10000


def test_ab_phase_pair_counts_four_per_cycle() -> None:
    # Both channels pulsing together are taken as a quadrature pair with A leading (forward):
    # 4 edges per cycle. Negative logic reverses it. A lone B edge with A OFF: B rising is
    # 00→01, a reverse step (−1).
    d = _drive(0x0002)
    d.advance(MS, LineSignal(25, False), LineSignal(25, False))
    assert d.monitor().cumulative_command_pls == 100
    d.advance(MS, LineSignal(0, False), LineSignal(0, True))
    assert d.monitor().cumulative_command_pls == 99
    n = _drive(0x0012)
    n.advance(MS, LineSignal(25, False), LineSignal(25, False))
    assert n.monitor().cumulative_command_pls == -100


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(-200, 200), min_size=1, max_size=30))
def test_matching_pulse_sign_pair_moves_exactly_as_sent(moves: list[int]) -> None:
    d = _drive(0x0001)
    for m in moves:
        d.advance(MS, LineSignal(abs(m), False), LineSignal(0, m >= 0))
    assert d.monitor().cumulative_command_pls == sum(moves)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(-200, 200), min_size=1, max_size=30))
def test_matching_fp_rp_pair_moves_exactly_as_sent(moves: list[int]) -> None:
    d = _drive(0x0000)
    for m in moves:
        d.advance(MS, LineSignal(max(m, 0), False), LineSignal(max(-m, 0), False))
    assert d.monitor().cumulative_command_pls == sum(moves)
