"""The trapezoid engine against hand-computed kinematics.

Slope convention (docs/hardware.md#fx3u-positioning): (max - bias) / accel time. With max 100 kHz,
bias 0 and 100 ms, the slope is 1e6 Hz/s, so from rest x(t) = 0.5 * 1e6 * t^2 pulses (t in s), i.e.
x(t_ns) = t_ns^2 / 2e12.
"""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.profile import PulseProfile, Ramp

MS = 1_000_000
RAMP = Ramp(bias_hz=0, max_hz=100_000, accel_time_ms=100, decel_time_ms=100)


def _hand_trapezoid_20000_at_50k(t_ns: int) -> Fraction:
    """20000 pulses at 50 kHz: accel 0-50 ms (1250 pls), cruise 50-400 ms at 50 kHz
    (17500 pls), decel 400-450 ms (1250 pls). Exact position at t."""
    t = Fraction(t_ns)
    if t <= 50 * MS:
        return t * t / (2 * 10**12)
    if t <= 400 * MS:
        return 1250 + (t - 50 * MS) * 50_000 / 10**9
    if t <= 450 * MS:
        r = 450 * MS - t  # mirror of the acceleration
        return 20_000 - r * r / (2 * 10**12)
    return Fraction(20_000)


def test_trapezoid_counts_and_duration_by_hand() -> None:
    p = PulseProfile()
    p.start_move(20_000, 50_000, RAMP)
    assert p.motion_end_ns() == 450 * MS
    total = 0
    counts = []
    while p.busy:
        n = p.advance(MS)
        counts.append(n)
        total += n
    assert total == 20_000
    assert len(counts) == 450  # the last pulse lands in the 450th millisecond
    assert counts[-1] > 0
    # half of the maximum speed (50 kHz) is reached in half the accel time: 1250 at 50 ms
    assert sum(counts[:50]) == 1250
    assert sum(counts[:10]) == 50  # 0.5 * 1e6 * 0.01^2
    assert sum(counts[:100]) == 1250 + 2500
    # cruise at 50 kHz: 50 pulses every ms
    assert set(counts[60:390]) == {50}


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(min_value=1, max_value=7 * MS), min_size=1, max_size=120))
def test_any_split_matches_the_exact_position(chunks: list[int]) -> None:
    p = PulseProfile()
    p.start_move(20_000, 50_000, RAMP)
    t = 0
    total = 0
    for dt in chunks:
        t += dt
        total += p.advance(dt)
        hand = _hand_trapezoid_20000_at_50k(t)
        assert total == hand.numerator // hand.denominator
    # one single advance over the same time lands in the same place
    q = PulseProfile()
    q.start_move(20_000, 50_000, RAMP)
    assert q.advance(t) == total


def test_triangle_when_too_short() -> None:
    # 1000 pulses cannot reach 100 kHz: peak where 0.5 * 1e6 * t^2 = 500 -> t = sqrt(1e-3) s
    p = PulseProfile()
    p.start_move(1000, 100_000, RAMP)
    end = p.motion_end_ns()
    assert end is not None
    exact_end_ns = 2 * (10**-3) ** 0.5 * 1e9  # 63_245_553.2 ns
    assert abs(float(end) - exact_end_ns) < 1.0
    assert p.advance(31 * MS) == 480  # floor(0.5 * 1e6 * 0.031^2) = floor(480.5)
    total = 480
    steps = 0
    while p.busy:
        total += p.advance(1000)  # 1 us steps
        steps += 1
    assert total == 1000
    # the last pulse lands in the microsecond containing 63.2455532 ms
    assert 31_000 + steps == 63_246


def test_bias_and_unequal_ramps() -> None:
    # bias 1 kHz, max 101 kHz: accel slope 100000/100 ms = 1e6 Hz/s, decel 100000/50 ms = 2e6.
    # 30000 pulses at 51 kHz: accel 50 ms, (1000+51000)/2*0.05 = 1300 pls; decel 25 ms,
    # 26000*0.025 = 650 pls; cruise 28050 pls / 51 kHz = 550 ms. Total 625 ms.
    ramp = Ramp(bias_hz=1000, max_hz=101_000, accel_time_ms=100, decel_time_ms=50)
    p = PulseProfile()
    p.start_move(30_000, 51_000, ramp)
    assert p.motion_end_ns() == 625 * MS
    assert p.advance(50 * MS) == 1300
    assert p.advance(550 * MS) == 28_050
    assert p.advance(25 * MS - 1) == 649  # the last pulse is exactly at 625 ms
    assert p.busy
    assert p.advance(1) == 1
    assert not p.busy


def test_speed_clamped_to_max_and_below_bias_is_constant() -> None:
    ramp = Ramp(bias_hz=2000, max_hz=10_000, accel_time_ms=10, decel_time_ms=10)
    p = PulseProfile()
    p.start_move(100, 1000, ramp)  # below bias: no ramp, 100 pulses at 1 kHz = 100 ms
    assert p.motion_end_ns() == 100 * MS
    p.start_run(50_000, ramp)  # clamped to 10 kHz after 10 ms of ramp from 2 kHz
    assert p.advance(10 * MS) == 60  # (2000 + 10000) / 2 * 0.01
    assert p.speed_hz() == 10_000


def test_run_then_decelerate_stop_keeps_the_fraction() -> None:
    p = PulseProfile()
    p.start_run(1000, RAMP)  # 1 ms ramp to 1 kHz: 0.5 pulse, then 1 pulse/ms
    assert p.advance(1000 * MS) == 999  # 999.5 pulses
    p.decelerate_stop(RAMP)  # 1 ms decel: another 0.5 pulse completes the 1000th
    assert p.advance(10 * MS) == 1
    assert not p.busy


def test_zero_accel_time_is_an_instant_step() -> None:
    ramp = Ramp(bias_hz=0, max_hz=100_000, accel_time_ms=0, decel_time_ms=0)
    p = PulseProfile()
    p.start_move(5000, 10_000, ramp)
    assert p.motion_end_ns() == 500 * MS
    assert p.advance(MS) == 10


def test_snapshot_restore_continues_identically() -> None:
    p = PulseProfile()
    p.start_move(20_000, 50_000, RAMP)
    p.advance(123 * MS + 17)
    q = PulseProfile()
    q.restore(p.snapshot())
    assert q == p
    assert [p.advance(MS) for _ in range(400)] == [q.advance(MS) for _ in range(400)]
