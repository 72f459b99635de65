"""Eqs. 17-18: start together, arrive together, whole Hz, and what rounding leaves."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cellspec.errors import ParameterError, UnreachableError
from hmi.linkage import link


def test_exact_case_by_hand() -> None:
    # Δ = (1000, 500, −300, 0), f_max = 1000 Hz: t = 1 s, f = 1000, 500, 300 Hz, w no move.
    m = link((0, 0, 300, 7), (1000, 500, 0, 7), f_max_hz=1000)
    assert m.ideal_time_s == 1.0
    assert [(a.axis, a.delta_pls, a.freq_hz) for a in m.moves] == [
        ("x", 1000, 1000), ("y", 500, 500), ("z", -300, 300)
    ]  # fmt: skip
    assert m.freq_hz("w") == 0 and m.move("w") is None
    assert m.duration_s == 1.0 and m.spread_s == 0.0


def test_rounding_spread_by_hand() -> None:
    # Δx = 300,000 at 100 kHz: t = 3 s. Δy = 100,001 wants 33,333.67 Hz: 33,334 Hz arrives at
    # 100001/33334 = 2.999970 s (0.030 ms early), 33,333 Hz at 3.000030 s (0.030 ms late):
    # 33,334 is nearer by 1e-9 s. Spread = 3 − 100001/33334.
    m = link((0, 0, 0, 0), (300_000, 100_001, 0, 0))
    assert m.freq_hz("x") == 100_000 and m.freq_hz("y") == 33_334
    assert m.spread_s == pytest.approx(3 - 100001 / 33334, abs=1e-12)


def test_tiny_move_is_held_at_f_min_and_arrives_early() -> None:
    # Δz = 1 pulse over t = 5 s wants 0.2 Hz; the FX3U's floor is 10 Hz: arrives at 0.1 s.
    m = link((0, 0, 0, 0), (500_000, 0, 1, 0))
    assert m.freq_hz("z") == 10
    assert m.spread_s == pytest.approx(5.0 - 0.1)


def test_no_move_at_all() -> None:
    m = link((5, 6, 7, 8), (5, 6, 7, 8))
    assert m.moves == () and m.duration_s == 0.0 and m.spread_s == 0.0


@given(st.lists(st.integers(-999_999, 999_999), min_size=8, max_size=8), st.integers(1000, 100_000))
def test_whole_hz_in_range_and_spread_bounded(p: list[int], f_max: int) -> None:
    a, b = (p[0], p[1], p[2], p[3]), (p[4], p[5], p[6], p[7])
    m = link(a, b, f_max_hz=f_max)
    deltas = [y - x for x, y in zip(a, b, strict=True)]
    assert len(m.moves) == sum(d != 0 for d in deltas)
    lead = max(abs(d) for d in deltas)
    if lead == 0:
        return
    t = lead / f_max
    assert max(mv.freq_hz for mv in m.moves) == f_max
    for mv in m.moves:
        assert isinstance(mv.freq_hz, int) and 10 <= mv.freq_hz <= f_max
        exact = abs(mv.delta_pls) / t
        if exact >= 11:  # not held at the floor: within one Hz, so within t/(exact − 1)
            assert abs(mv.time_s - t) <= t / (exact - 1) + 1e-12
        else:
            assert mv.freq_hz in (10, 11) or abs(mv.freq_hz - exact) <= 1


def test_bad_inputs() -> None:
    with pytest.raises(ParameterError, match="f_max_hz = 200000"):
        link((0, 0, 0, 0), (1, 0, 0, 0), f_max_hz=200_000)
    with pytest.raises(UnreachableError, match="target x = 1000000"):
        link((0, 0, 0, 0), (1_000_000, 0, 0, 0))
    with pytest.raises(ParameterError, match="whole numbers"):
        link((0, 0, 0, 0), (1.5, 0, 0, 0))  # type: ignore[arg-type]
