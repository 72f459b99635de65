"""The paper's kinematics: round trips, hand-worked values, the eq. 15 misprint, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellspec.description import Axes, Geometry, LinearAxis
from cellspec.errors import UnreachableError
from cellspec.loader import load_cell
from hmi.kinematics import (
    DistancePoint,
    Kinematics,
    UnreachablePointsError,
    round_pls,
    x_d_eq15_misprint,
)

CELL = load_cell()
KIN = Kinematics.from_cell(CELL)
G = CELL.geometry
AX = CELL.axes
# Independent of the module: divs from the transmission (eq. 9's definitions).
X_DIV = 10000 / 20.0  # pls/mm: PA05 / lead
Y_DIV = 10000 * 50 / (2 * math.pi)  # pls/rad
Z_DIV = 10000 * 80 / (2 * math.pi)
W_DIV = 10000 * 30 / (2 * math.pi)


def tool_point(x_dis: float, theta1: float, theta2: float) -> tuple[float, float, float]:
    """The frame written out by hand (docs/kinematics.md), not with the module's code."""
    rho = x_dis + G.rx_mm + G.r_mm * math.cos(theta1) + G.rxy_mm
    return (
        rho * math.cos(theta2) - G.rxy_mm,
        rho * math.sin(theta2),
        G.r_mm * math.sin(theta1) - G.rz_mm,
    )


# The reachable workspace, in joint terms: every axis inside its travel (w follows −θ2).
x_dis_st = st.floats(AX.x.travel_min_mm, AX.x.travel_max_mm)
theta1_st = st.floats(math.radians(AX.z.travel_min_deg), math.radians(AX.z.travel_max_deg))
theta2_st = st.floats(math.radians(AX.y.travel_min_deg), math.radians(AX.y.travel_max_deg))


def test_divs_follow_the_transmission() -> None:
    assert KIN.x_div == pytest.approx(X_DIV)
    assert KIN.y_div == pytest.approx(Y_DIV)
    assert KIN.z_div == pytest.approx(Z_DIV)
    assert KIN.w_div == pytest.approx(W_DIV)
    assert AX.wrist_ratio == pytest.approx(-30 / 50)


def test_zero_pulses_is_the_front_limit_pose() -> None:
    x, y, z = KIN.pulses_to_distance(0, 0, 0)
    assert (float(x), float(y), float(z)) == pytest.approx((G.r_mm + G.rx_mm, 0.0, -G.rz_mm))


def test_hand_worked_point() -> None:
    # x_dis = 100 mm, θ1 = 30°, θ2 = 60°: ρ = 100 + 120 + 700·cos30° + 400 = 1226.2178 mm,
    # x_d = ρ/2 − 400 = 213.1089, y_d = ρ·√3/2 = 1061.9358, z_d = 700/2 − 250 = 100.
    xp, yp, zp = 100 * X_DIV, math.radians(60) * Y_DIV, math.radians(30) * Z_DIV
    x, y, z = KIN.pulses_to_distance(xp, yp, zp)
    assert (float(x), float(y), float(z)) == pytest.approx((213.1089, 1061.9358, 100.0), abs=1e-4)
    back = KIN.distance_to_pulses(213.10889, 1061.93575, 100.0)
    assert [float(v) for v in back] == pytest.approx([xp, yp, zp], abs=0.05)


@settings(max_examples=300)
@given(x_dis_st, theta1_st, theta2_st)
def test_round_trip_over_the_workspace(x_dis: float, theta1: float, theta2: float) -> None:
    p = tool_point(x_dis, theta1, theta2)
    pulses = KIN.distance_to_pulses(*p)
    assert [float(v) for v in pulses] == pytest.approx(
        [x_dis * X_DIV, theta2 * Y_DIV, theta1 * Z_DIV], abs=1e-6
    )
    back = KIN.pulses_to_distance(*pulses)
    assert max(abs(float(b) - a) for a, b in zip(p, back, strict=True)) < 1e-9


@settings(max_examples=100)
@given(
    st.integers(0, 500_000),
    st.integers(int(-85 * math.pi / 180 * Y_DIV) + 1, int(85 * math.pi / 180 * Y_DIV) - 1),
    st.integers(int(-60 * math.pi / 180 * Z_DIV) + 1, int(45 * math.pi / 180 * Z_DIV) - 1),
)
def test_pulses_round_trip(xp: int, yp: int, zp: int) -> None:
    back = KIN.distance_to_pulses(*KIN.pulses_to_distance(xp, yp, zp))
    assert [float(v) for v in back] == pytest.approx([xp, yp, zp], abs=1e-6)
    assert [int(round_pls(v)) for v in back] == [xp, yp, zp]


@settings(max_examples=30)
@given(st.integers(1, 4), st.integers(1, 5), st.integers(0, 2**32 - 1))
def test_vectorized_any_shape(rows: int, cols: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = (rows, cols)
    x_dis = rng.uniform(AX.x.travel_min_mm, AX.x.travel_max_mm, shape)
    t1 = np.radians(rng.uniform(AX.z.travel_min_deg, AX.z.travel_max_deg, shape))
    t2 = np.radians(rng.uniform(AX.y.travel_min_deg, AX.y.travel_max_deg, shape))
    pts = np.vectorize(tool_point)(x_dis, t1, t2)
    pulses = KIN.distance_to_pulses(*pts)
    assert all(p.shape == shape for p in pulses)
    np.testing.assert_allclose(pulses[0], x_dis * X_DIV, atol=1e-6)
    back = KIN.pulses_to_distance(*pulses)
    for a, b in zip(pts, back, strict=True):
        np.testing.assert_allclose(b, a, atol=1e-9, rtol=0)


def test_eq15_is_the_misprint() -> None:
    # Same pose through eq. 16 (the module) and eq. 15 as printed: for θ2 ≠ 0 eq. 15 misses.
    x_dis, t1, t2 = 300.0, math.radians(10), math.radians(40)
    x_true = tool_point(x_dis, t1, t2)[0]
    x16 = float(KIN.pulses_to_distance(x_dis * X_DIV, t2 * Y_DIV, t1 * Z_DIV)[0])
    x15 = float(x_d_eq15_misprint(G, x_dis, t1, t2))
    assert x16 == pytest.approx(x_true, abs=1e-9)
    # ρ = 300 + 120 + 700·cos10° + 400 = 1509.366; eq. 15 gives ρ/cos40° − 400 ≈ 1570.3,
    # eq. 16 ρ·cos40° − 400 ≈ 756.2: eq. 15 is off by more than 800 mm.
    assert x15 - x16 > 800
    # At θ2 = 0 the two agree (cos θ2 = 1), which is how the misprint hides.
    assert float(x_d_eq15_misprint(G, x_dis, t1, 0.0)) == pytest.approx(
        tool_point(x_dis, t1, 0.0)[0]
    )


def test_wrist_follows_the_waist_backwards() -> None:
    # θ2 = +10°: the wrist turns −10° at the joint, i.e. −10/360 · 30 motor revs.
    yp = math.radians(10) * Y_DIV
    assert float(KIN.wrist_pls(yp)) == pytest.approx(-(10 / 360) * 30 * 10000)


def test_rounding_rule_and_error() -> None:
    assert [float(v) for v in round_pls([2.5, -2.5, 2.4999, -0.5, 0.49])] == [3, -3, 2, -1, 0]
    p = DistancePoint(1200.0, -150.0, -400.0)
    joints = KIN.point_to_joints(p)
    err = KIN.rounding_error_mm(p, joints)
    # Half a pulse on each axis moves the tool at most 0.5/x_div + ρ·0.5/y_div + R·0.5/z_div.
    rho = math.hypot(p.x_mm + G.rxy_mm, p.y_mm)
    bound = 0.5 / X_DIV + rho * 0.5 / Y_DIV + G.r_mm * 0.5 / Z_DIV
    assert 0 < err <= bound
    assert joints.w_pls == int(round_pls(-joints.y_pls / Y_DIV * W_DIV))


@pytest.mark.parametrize(
    ("point", "rule"),
    [
        ((1200.0, 0.0, 500.0), "|z_d + R_z| > R"),
        ((-450.0, 0.0, -250.0), "x_d + R_xy ≤ 0"),
        ((2600.0, 0.0, -250.0), "beyond x travel [0.0, 1000.0] mm"),
        ((1000.0, 0.0, 300.0), "beyond z (small arm) travel [-60.0, 45.0]°"),
        ((-390.0, 1200.0, -250.0), "beyond y (waist) travel [-85.0, 85.0]°"),
    ],
)
def test_unreachable_point_names_point_and_limit(
    point: tuple[float, float, float], rule: str
) -> None:
    with pytest.raises(UnreachableError) as info:
        KIN.distance_to_pulses(*point)
    text = str(info.value)
    assert rule in text
    assert f"x={point[0]:.6g}" in text


def test_fx3u_range_is_a_limit() -> None:
    # A 1 mm lead gives 10,000 pls/mm: 150 mm of x travel is 1,500,000 pulses.
    axes = Axes(LinearAxis(1.0, 10000, 0.0, 200.0), AX.y, AX.z, AX.w)
    kin = Kinematics(Geometry(700, 120, 250, 400), axes)
    x = tool_point(150.0, 0.0, 0.0)[0]
    with pytest.raises(UnreachableError, match="x pulse coordinate beyond the FX3U range ±999,999"):
        kin.distance_to_pulses(x, 0.0, -250.0)
    kin.distance_to_pulses(tool_point(99.9999, 0.0, 0.0)[0], 0.0, -250.0)  # 999,999 is fine


def test_vectorized_error_says_which_elements() -> None:
    x = np.array([[1200.0, 1200.0, 1200.0], [1200.0, -500.0, 1200.0]])
    z = np.array([[-250.0, 600.0, -250.0], [-250.0, -250.0, -250.0]])
    with pytest.raises(UnreachablePointsError) as info:
        KIN.distance_to_pulses(x, 0.0, z)
    assert info.value.failed_indices == [(0, 1), (1, 1)]
    assert "2 of 6 points unreachable" in str(info.value)
    assert "element [0, 1]" in str(info.value) and "element [1, 1]" in str(info.value)
    # unchecked, the good elements still come out right
    xp, _, _ = KIN.distance_to_pulses(x, 0.0, z, check=False)
    assert float(xp[0, 0]) == pytest.approx((1200.0 - 120 - 700) * X_DIV)


def test_pulses_beyond_travel_raise_on_reverse() -> None:
    with pytest.raises(UnreachableError, match="beyond x travel"):
        KIN.pulses_to_distance(-1, 0, 0)
    with pytest.raises(UnreachableError, match="FX3U range"):
        KIN.pulses_to_distance(1_000_000, 0, 0)
