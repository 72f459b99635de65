"""The point-set path: ten segments, intermediate points, and how straight the moves run."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from cellspec.errors import ConfigError
from cellspec.loader import load_cell
from hmi.kinematics import Kinematics
from hmi.linkage import link
from hmi.path import chord_deviation_mm, sample_linked_path
from hmi.plan import plan_job

CELL = load_cell()
KIN = Kinematics.from_cell(CELL)
R = CELL.geometry.r_mm


def arc_deviation(theta_a: float, theta_b: float) -> float:
    """Largest horizontal bulge when θ1 runs linearly from θa to θb and x_dis linearly between
    values that keep the ends on one vertical: R·max(cos θ − chord), found by calculus:
    d/dθ [cos θ − m·θ] = 0 at θ* = asin(−m), m the chord's slope (if θ* lies between)."""
    m = (math.cos(theta_b) - math.cos(theta_a)) / (theta_b - theta_a)
    t = math.asin(-m)
    assert min(theta_a, theta_b) <= t <= max(theta_a, theta_b)
    return R * (math.cos(t) - (math.cos(theta_a) + m * (t - theta_a)))


def test_ten_segments_in_the_papers_order() -> None:
    job = plan_job(CELL, boxes=2)
    box = job.boxes[0]
    route = [box.segments[0].start] + [s.end for s in box.segments]
    assert route == ["P", "P1", "P2", "P1", "P", "Q2", "Q1", "Q", "Q1", "Q2", "P"]
    assert [(s.end, s.action) for s in box.segments if s.action] == [
        ("P2", "grip"),
        ("Q", "release"),
    ]


def test_direct_pick_move_is_an_arc_of_the_small_arm() -> None:
    # P and P2 of the default cell share x and y pulses, θ1 = ±30°: direct, only z moves and
    # the tool swings R·(1 − cos 30°) = 93.78 mm off the vertical at θ1 = 0.
    job = plan_job(CELL, boxes=1)
    assert job.direct_p_p2_deviation_mm == pytest.approx(
        R * (1 - math.cos(math.radians(30))), abs=0.01
    )


def test_p1_makes_the_pick_move_straighter() -> None:
    job = plan_job(CELL, boxes=1)
    box = job.boxes[0]
    p = box.point("P").joints
    t_p = p.z_pls / KIN.z_div
    t_p1 = box.point("P1").joints.z_pls / KIN.z_div
    assert t_p1 == 0.0  # P1 at the arm-horizontal height
    expected = arc_deviation(t_p, 1e-12)  # 30° → 0: 23.04 mm
    assert box.segments[0].deviation_mm == pytest.approx(expected, abs=0.02)
    assert box.segments[1].deviation_mm == pytest.approx(expected, abs=0.02)
    assert expected == pytest.approx(23.04, abs=0.01)
    assert job.direct_p_p2_deviation_mm > 4 * expected


def test_q1_keeps_clear_of_upper_layers() -> None:
    job = plan_job(CELL)
    for box in job.boxes:
        q, q1, q2 = (box.point(n).target for n in ("Q", "Q1", "Q2"))
        assert q1.z_mm == max(CELL.path.q1_z_mm, q.z_mm + CELL.path.q1_clearance_mm)
        assert q.z_mm < q1.z_mm < q2.z_mm
        assert (q1.x_mm, q1.y_mm) == (q.x_mm, q.y_mm) == (q2.x_mm, q2.y_mm)
        assert q2.z_mm == box.point("P").target.z_mm
    assert len(job.boxes) == 27  # every box of the default pallet is reachable


def test_rounding_error_per_point_is_small() -> None:
    job = plan_job(CELL)
    worst = max(p.rounding_error_mm for b in job.boxes for p in b.points)
    # half a pulse per axis: 0.5/500 + ρ_max·0.5/79577 + 700·0.5/127324 mm, ρ_max < 2.2 m
    assert worst <= 0.001 + 2200 * 0.5 / 79577.47 + 700 * 0.5 / 127323.95


def test_chord_deviation_of_a_straight_line_is_zero() -> None:
    move = link((100_000, 0, 0, 0), (300_000, 0, 0, 0))  # x only: a straight radial line
    path = sample_linked_path(KIN, move)
    assert chord_deviation_mm(path) == pytest.approx(0.0, abs=1e-9)
    assert path[-1, 0] - path[0, 0] == pytest.approx(200_000 / 500)


def test_p1_outside_the_pick_move_is_refused() -> None:
    cell = replace(CELL, path=replace(CELL.path, p1_z_mm=200.0))
    with pytest.raises(ConfigError) as info:
        plan_job(cell, boxes=1)
    text = str(info.value)
    assert "path.p1_z_mm" in text and "200.0" in text and "between the pick point" in text


def test_too_many_boxes_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"boxes must be 1\.\.27"):
        plan_job(CELL, boxes=28)
