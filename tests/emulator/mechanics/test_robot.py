"""Robot mechanics: transmissions, tool point D, wrist heading, switches, hard stops, gripper.

Geometry and transmissions are the default cell's (cellspec/data/cell.toml): R = 700,
R_x = 120, R_z = 250, R_xy = 400 mm; x lead 20 mm; reducers 50 (y), 80 (z), 30 (w);
10,000 command pulses per motor revolution.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellspec.description import Axes, Geometry, LinearAxis, RotaryAxis
from cellspec.errors import ConfigError, StateError
from emulator.mechanics.robot import AxisSwitches, Robot, SwitchLayout

N = 4_194_304
GEOM = Geometry(r_mm=700.0, rx_mm=120.0, rz_mm=250.0, rxy_mm=400.0)
AXES = Axes(
    x=LinearAxis(20.0, 10000, 0.0, 1000.0),
    y=RotaryAxis(50.0, 10000, -85.0, 85.0),
    z=RotaryAxis(80.0, 10000, -60.0, 45.0),
    w=RotaryAxis(30.0, 10000, -150.0, 150.0),
)


def enc_rot(deg: float, ratio: float) -> int:
    return round(deg / 360.0 * ratio * N)


def test_joints_from_the_transmissions() -> None:
    r = Robot(GEOM, AXES)
    # 2.5 motor rev × 20 mm = 50 mm; y: 12.5 of 50 rev per joint rev = 90°; z: −10 of 80 rev =
    # −45°; w: 7.5 of 30 rev = 90°.
    r.set_motor_positions(5 * N // 2, 25 * N // 2, -10 * N, 15 * N // 2)
    j = r.joints()
    assert j.x_mm == 50.0
    assert j.y_rad == pytest.approx(math.pi / 2, abs=1e-12)
    assert j.z_rad == pytest.approx(-math.pi / 4, abs=1e-12)
    assert j.w_rad == pytest.approx(math.pi / 2, abs=1e-12)


@pytest.mark.parametrize(
    ("x_mm", "y_deg", "z_deg", "expected"),
    [
        # at the origin: D = (R + R_x, 0, −R_z)
        (0.0, 0.0, 0.0, (820.0, 0.0, -250.0)),
        # 100 mm out, arm horizontal, waist 90°: ρ = 100 + 400 + 700 + 120 = 1320 from O_y
        (100.0, 90.0, 0.0, (-400.0, 1320.0, -250.0)),
        # arm up 30°: R cos = 606.218, R sin = 350; waist 0
        (0.0, 0.0, 30.0, (700 * math.cos(math.pi / 6) + 120.0, 0.0, 100.0)),
        # waist −30°, 200 mm: ρ = 1420; x = 1420·cos30° − 400 = 829.756, y = −710
        (200.0, -30.0, 0.0, (1420 * math.sqrt(3) / 2 - 400.0, -710.0, -250.0)),
    ],
)
def test_tool_point_hand_values(
    x_mm: float, y_deg: float, z_deg: float, expected: tuple[float, float, float]
) -> None:
    r = Robot(GEOM, AXES)
    r.set_motor_positions(round(x_mm / 20.0 * N), enc_rot(y_deg, 50), enc_rot(z_deg, 80), 0)
    assert r.tool_point_mm() == pytest.approx(expected, abs=1e-4)


joint_ranges = st.tuples(
    st.integers(0, 50 * N),
    st.integers(-590 * N // 100, 590 * N // 100),
    st.integers(-13 * N, 10 * N),
)


@settings(max_examples=200, deadline=None)
@given(joint_ranges)
def test_tool_point_matches_the_closed_form(enc: tuple[int, int, int]) -> None:
    x_enc, y_enc, z_enc = enc
    r = Robot(GEOM, AXES)
    r.set_motor_positions(x_enc, y_enc, z_enc, 0)
    x_dis = x_enc / N * 20.0
    t2 = y_enc / N / 50.0 * 2 * math.pi
    t1 = z_enc / N / 80.0 * 2 * math.pi
    rho = x_dis + GEOM.rx_mm + GEOM.r_mm * math.cos(t1) + GEOM.rxy_mm
    expected = (
        rho * math.cos(t2) - GEOM.rxy_mm,
        rho * math.sin(t2),
        GEOM.r_mm * math.sin(t1) - GEOM.rz_mm,
    )
    assert r.tool_point_mm() == pytest.approx(expected, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(joint_ranges)
def test_tool_point_agrees_with_the_hmi_kinematics(enc: tuple[int, int, int]) -> None:
    kin_mod = pytest.importorskip("hmi.kinematics")
    kin = kin_mod.Kinematics(geometry=GEOM, axes=AXES)
    r = Robot(GEOM, AXES)
    r.set_motor_positions(enc[0], enc[1], enc[2], 0)
    pls = [e * 10000 / N for e in enc]  # command pulses the shaft positions correspond to
    hx, hy, hz = kin.pulses_to_distance(*pls, check=False)
    assert r.tool_point_mm() == pytest.approx((float(hx), float(hy), float(hz)), abs=1e-6)


def test_wrist_following_the_waist_keeps_the_heading() -> None:
    r = Robot(GEOM, AXES)
    y_pls = 50000  # waist pulses (5 motor rev); the wrist gets y × wrist_ratio (−30/50)
    w_pls = round(y_pls * AXES.wrist_ratio)
    r.set_motor_positions(0, y_pls * N // 10000, 0, w_pls * N // 10000)
    assert r.joints().y_rad == pytest.approx(5 / 50 * 2 * math.pi)  # 36°
    assert r.gripper_heading_rad() == pytest.approx(0.0, abs=1e-12)
    r.set_motor_positions(0, y_pls * N // 10000, 0, 0)
    assert r.gripper_heading_rad() == pytest.approx(5 / 50 * 2 * math.pi)


def test_default_switch_placement_suits_a_dszr_from_the_far_side() -> None:
    # FX3U DSZR defaults (docs/hardware.md#positioning-instructions): 50 kHz return, 1 kHz creep,
    # 100 kHz per 100 ms; it stops at the first Z phase past the DOG's rear end, which
    # Mitsubishi advises about half a motor revolution before that Z phase.
    # Slowing 50 → 1 kHz takes 49 ms over (50,000 + 1,000)/2 × 0.049 = 1,249.5 pulses; at
    # 50 kHz the motor lags the command by droop = v/Kp = 5 rev/s / 37 = 0.1351 rev, and a
    # 10 ms scan sees the DOG up to 500 pulses (0.05 rev) late.
    lay = SwitchLayout.default(AXES)
    decel_rev = 1249.5 / 10000
    lag_rev = 5.0 / 37.0
    late_rev = 0.05
    pitches = {"x": 20.0, "y": 360 / 50, "z": 360 / 80, "w": 360 / 30}
    for name, pitch in pitches.items():
        sw: AxisSwitches = getattr(lay, name)
        near_rev, far_rev = sw.dog_min / pitch, sw.dog_max / pitch
        assert near_rev == pytest.approx(0.5)  # rear end half a revolution before joint 0
        assert far_rev - near_rev > lag_rev + late_rev + decel_rev  # creeping at the rear end
        assert far_rev < 1.0  # the Z phase past the rear end is joint 0, not another one
        assert sw.limit_min < 0.0  # the origin-side limit lies beyond the home
    assert (lay.x.dog_min, lay.x.dog_max) == pytest.approx((10.0, 18.0))
    assert (lay.x.limit_min, lay.x.limit_max) == pytest.approx((-5.0, 1005.0))
    assert (lay.x.hard_min, lay.x.hard_max) == pytest.approx((-20.0, 1020.0))


def test_switch_states_follow_the_joint() -> None:
    r = Robot(GEOM, AXES)
    at = {  # x in mm → (dog, front limit, rear limit)
        -4.0: (False, False, False),
        -6.0: (False, True, False),
        0.0: (False, False, False),
        9.9: (False, False, False),
        10.1: (True, False, False),
        17.9: (True, False, False),
        18.1: (False, False, False),
        1004.0: (False, False, False),
        1006.0: (False, False, True),
    }
    for x_mm, expected in at.items():
        r.set_motor_positions(round(x_mm / 20.0 * N), 0, 0, 0)
        s = r.switches()["x"]
        assert (s.dog, s.limit_min, s.limit_max) == expected, x_mm
    r.set_motor_positions(0, enc_rot(87.0, 50), 0, 0)  # y beyond 85 + 0.25·7.2 = 86.8°
    assert r.switches()["y"].limit_max and not r.switches()["y"].dog


def test_hard_stop_clamps_and_latches_a_crash() -> None:
    r = Robot(GEOM, AXES)
    r.set_motor_positions(round(1030.0 / 20.0 * N), 0, 0, 0)
    assert r.beyond_travel() == {"x": True, "y": False, "z": False, "w": False}
    assert r.joints().x_mm == 1020.0
    r.set_motor_positions(0, 0, 0, 0)
    assert r.beyond_travel()["x"] is False and r.crashed()["x"] is True
    r.clear_crash()
    assert not any(r.crashed().values())


def _x_points_enc() -> list[float]:
    """The x switch points and hard stops in shaft encoder pulses (N per 20 mm lead)."""
    sw = SwitchLayout.default(AXES).x
    pts = (sw.dog_min, sw.dog_max, sw.limit_min, sw.limit_max, sw.hard_min, sw.hard_max)
    return [v * (N / 20.0) for v in pts]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 5), st.integers(-3, 3), st.booleans()), min_size=1, max_size=40
    )
)
def test_switches_and_crash_flags_track_every_position(
    walk: list[tuple[int, int, bool]],
) -> None:
    """Positions hop between the x switch points (each point ± a few pulses, where a switch
    flips); after each move the states equal the switch definitions evaluated afresh, and a
    crash is flagged whenever the shaft is beyond a hard stop, also after a clear."""
    pts = _x_points_enc()
    dog_min, dog_max, lim_min, lim_max, hard_min, hard_max = pts
    r = Robot(GEOM, AXES)
    for point, offset, clear in walk:
        enc = math.floor(pts[point]) + offset
        if clear:
            r.clear_crash()
        r.set_motor_positions(enc, 0, 0, 0)
        s = r.switch_states[0]
        assert (s.dog, s.limit_min, s.limit_max) == (
            dog_min <= enc <= dog_max,
            enc < lim_min,
            enc > lim_max,
        ), enc
        assert r.switches()["x"] == s
        if not hard_min <= enc <= hard_max:
            assert r.crashed()["x"], enc


def test_restore_recomputes_the_switches() -> None:
    r = Robot(GEOM, AXES)
    snap = r.snapshot()
    r.set_motor_positions(round(1006.0 / 20.0 * N), 0, 0, 0)
    assert r.switches()["x"].limit_max
    r.restore(snap)  # back at 0 mm: off the DOG (home is past its rear end), no limit
    assert (r.switches()["x"].dog, r.switches()["x"].limit_max) == (False, False)


def test_bad_switch_layout_is_refused() -> None:
    good = SwitchLayout.default(AXES)
    with pytest.raises(ConfigError, match=r"switches\.z: need hard_min < limit_min"):
        SwitchLayout(good.x, good.y, AxisSwitches(1.0, -1.0, -5.0, 5.0, -9.0, 9.0), good.w)


def test_gripper_and_snapshot() -> None:
    r = Robot(GEOM, AXES)
    r.close_gripper(7)
    assert r.gripper_closed and r.held_box == 7
    with pytest.raises(StateError, match="already closed"):
        r.close_gripper(8)
    r.set_motor_positions(1, 2, 3, 4)
    snap = r.snapshot()
    other = Robot(GEOM, AXES)
    other.restore(snap)
    assert other.snapshot() == snap and other.held_box == 7
    assert r.open_gripper() == 7 and not r.gripper_closed and r.held_box is None
    with pytest.raises(StateError, match="malformed"):
        other.restore({**snap, "motor_enc": [1, 2]})
    assert other.snapshot() == snap


@settings(max_examples=60, deadline=None)
@given(st.integers(-3_000_000, 3_000_000), st.integers(0, 3))
def test_inside_its_band_a_shaft_changes_no_switch_and_one_step_past_an_end_does(
    enc: int, k: int
) -> None:
    """switch_bands(), which the field link's master trusts to skip waiting for the
    mechanics: every position in [lo, hi) gives the same states; lo - 1 and hi give another
    state or a crash (a band end is a switch point or a hard stop)."""
    r = Robot(GEOM, AXES)
    pos = [0, 0, 0, 0]

    def at(e: int) -> tuple[object, bool]:
        pos[k] = e
        r.clear_crash()
        r.set_motor_positions(*pos)
        return r.switch_states[k], r.crashed()["xyzw"[k]]

    start = at(enc)
    lo, hi = r.switch_bands()[k]
    assert lo <= enc < hi
    for e in (lo, hi - 1):
        if math.isfinite(e):
            assert at(int(e)) == start
    for e in (lo - 1, hi):
        if math.isfinite(e):
            assert at(int(e)) != start
