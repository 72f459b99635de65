"""Homing at cell level, from every starting case, through the register contract (cmd_home).

x follows the paper's sequence (DPLSY to the rear limit, then DSZR X000 X001 Y000 M200); y and
z run DSZR directly; w runs the FX2N-1PG's zero return off its half-travel DOG. Each case is one
cell whose four axes all start in that case ([start] in the TOML); it is homed once and shared.

Expected values come from the hardware rules and the program's speeds (test_cell_support's
docstring has the switch positions): current values 0 after the zero return, every joint at
its Z phase (joint 0) within two creep pulses (the zero signal is seen one scan late and the
clear signal reaches the drive one scan after the stop: ≤ 2 scans × 1 kHz × 1 ms), homing no
faster than the distance each axis must travel at the speed it may use.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import pytest

from emulator.cell import Cell
from tests.helpers.cell import (
    AXES,
    CLEAR_PULSE_MS,
    CREEP_HZ,
    DOG,
    DPLSY_HZ,
    QUICK,
    RATIO,
    SCAN_NS,
    START,
    X_DIV_PLS_PER_MM,
    X_DOG_NEAR_MM,
    X_REAR_LIMIT_MM,
    ZERO_RETURN_HZ,
    command,
    current_values,
    flag,
    homed,
    make_cell,
    positions,
    reset,
)

Z_PHASE_TOLERANCE_PLS = 2.1  # 2 scans of creep (see the module docstring), + float margin
W_JOG_HZ = 10_000  # FX2N-1PG BFM#8,#7 JOG speed default (R, fx2n_1pg_bfm); not set by the program
AXIS_HOMED_M = {"x": 310, "y": 311, "z": 312, "w": 313}  # palletizer.il's per-axis homed flags
CLEAR_Y = {"x": 0o4, "z": 0o5, "y": 0o6}  # DSZR clear signal: Y004/Y005/Y006 for Y000/Y001/Y002


def pls_per_deg(axis: str) -> float:
    return 10_000 * RATIO[axis] / 360.0


@dataclass
class HomingRun:
    cell: Cell
    time_s: float = 0.0
    axis_homed_s: dict[str, float] = field(default_factory=dict)
    max_x_mm: float = -1e9
    clear_on_ms: dict[str, int] = field(default_factory=lambda: dict.fromkeys(AXES, 0))


def home_and_watch(cell: Cell, max_s: float, until_axis: str | None = None) -> HomingRun:
    """cmd_home, then one scan at a time until st_homed (or `until_axis` homed, or max_s),
    recording when each axis's homed flag rose, how far x went and the clear pulses."""
    rec = HomingRun(cell)
    t0 = cell.now_ns
    command(cell, "cmd_home")
    mem = cell.memory
    scans = int(max_s * 1e9) // SCAN_NS
    tail = 2 * CLEAR_PULSE_MS  # keep watching the clear signals this many scans after homing
    for _ in range(scans):
        cell.step(1)
        t = (cell.now_ns - t0) / 1e9
        rec.max_x_mm = max(rec.max_x_mm, cell.encoder_in_command_pulses("x") / X_DIV_PLS_PER_MM)
        for axis, y in CLEAR_Y.items():
            rec.clear_on_ms[axis] += mem.y[y]
        rec.clear_on_ms["w"] += cell.pg.clr
        if rec.time_s:
            tail -= 1
            if not tail:
                break
            continue
        for axis, m in AXIS_HOMED_M.items():
            if mem.m[m] and axis not in rec.axis_homed_s:
                rec.axis_homed_s[axis] = t
        if homed(cell):
            rec.time_s = t
            for axis in AXES:  # the last axis's flag is set and cleared in the same scan
                rec.axis_homed_s.setdefault(axis, t)
        elif until_axis is not None and until_axis in rec.axis_homed_s:
            break
    if not rec.time_s:
        rec.time_s = (cell.now_ns - t0) / 1e9
    return rec


PASSING = ("front", "on_dog", "beyond")
# One cell per case, all four axes in that case; except that the "beyond" cell has w at its
# far limit instead (w cannot home from beyond its DOG: test_w_homes_from_beyond_its_dog).
CELL_START = {case: dict(START[case]) for case in PASSING}
CELL_START["beyond"]["w"] = START["far"]["w"]


@functools.cache
def homing(case: str) -> HomingRun:
    return home_and_watch(make_cell(CELL_START[case]), max_s=40.0)


def creep_s(axis: str) -> float:
    """Every zero return creeps at least from the DOG's rear end to the Z phase past it."""
    rear = DOG[axis][0]
    per_unit = X_DIV_PLS_PER_MM if axis == "x" else pls_per_deg(axis)
    return rear * per_unit / CREEP_HZ


def x_lower_bound_s(x0_mm: float) -> float:
    """x must run from x0 to the rear limit (DPLSY, 50 kHz), back to the DOG's rear end
    (DSZR, ≤ 50 kHz) and creep from there to 0."""
    up = (X_REAR_LIMIT_MM - x0_mm) * X_DIV_PLS_PER_MM / DPLSY_HZ
    back = (X_REAR_LIMIT_MM - X_DOG_NEAR_MM) * X_DIV_PLS_PER_MM / ZERO_RETURN_HZ
    return up + back + creep_s("x")


def axis_lower_bound_s(case: str, axis: str) -> float:
    """Each axis's own homing time, lower bound, from its sequence and speeds."""
    a0 = CELL_START[case][axis]
    if axis == "x":
        return x_lower_bound_s(a0)
    ppd = pls_per_deg(axis)
    rear, front = DOG[axis]
    origin_limit = {"y": -86.8, "z": -61.125, "w": -153.0}[axis]
    if axis == "w":
        if case == "on_dog":  # JOG + off the half-travel DOG first, at the 1PG's JOG speed
            return (front - a0) * ppd / W_JOG_HZ
        return a0 * ppd / ZERO_RETURN_HZ  # front, and w from its far limit: toward 0
    if case == "on_dog":  # DSZR case B: off the DOG's front end, back through the DOG
        fast = ((front - a0) + (front - rear)) * ppd / ZERO_RETURN_HZ
    elif case == "beyond":  # case C: to the origin-side limit, past the DOG, back through it
        fast = ((a0 - origin_limit) + (front - origin_limit) + (front - rear)) * ppd
        fast /= ZERO_RETURN_HZ
    else:  # front (and the far limit): toward the origin to the DOG's rear end
        fast = (a0 - rear) * ppd / ZERO_RETURN_HZ
    return fast + creep_s(axis)


# ---- after homing: the registers and the machine --------------------------------------
@pytest.mark.parametrize("case", PASSING)
def test_homing_sets_homed_and_clears_every_current_value(case: str) -> None:
    run = homing(case)
    cell = run.cell
    assert flag(cell, "st_homed") and not flag(cell, "st_homing") and not flag(cell, "st_alarm")
    assert current_values(cell) == (0, 0, 0)  # D8340, D8360, D8350 cleared by DSZR
    assert positions(cell) == (0, 0, 0, 0)  # D110-D117, w from the 1PG's BFM#26-27
    assert cell.pg.current_address() == 0


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("case", PASSING)
def test_homing_stops_every_joint_on_its_z_phase(case: str, axis: str) -> None:
    cell = homing(case).cell
    cell.step(200)  # let the loops settle: the clear signal already dropped the droop
    assert abs(cell.encoder_in_command_pulses(axis)) <= Z_PHASE_TOLERANCE_PLS
    assert abs(cell.drives[axis].droop_enc) * 10_000 <= 4_194_304  # < 1 command pulse


@pytest.mark.parametrize("case", PASSING)
def test_every_dszr_axis_stops_outside_its_dog_and_off_the_limits(case: str) -> None:
    # docs/hardware.md#positioning-instructions (R): the stop is at the first Z phase past the
    # DOG's rear end; the x front limit lies beyond the home. The wrist's 1PG counts from its
    # half-travel cam's front end (#3 b13 = 0), so w stays on its cam.
    cell = homing(case).cell
    sw = cell.robot.switches()
    for axis in ("x", "y", "z"):
        assert (sw[axis].dog, sw[axis].limit_min, sw[axis].limit_max) == (False, False, False)
    assert cell.memory.x[0o0] == 0 and cell.memory.x[0o2] == 0 and cell.memory.x[0o4] == 0
    assert sw["w"].dog and not sw["w"].limit_min


@pytest.mark.parametrize("case", PASSING)
def test_homing_time_is_plausible(case: str) -> None:
    run = homing(case)
    lower = max(axis_lower_bound_s(case, a) for a in AXES)
    # upper: creep through the whole DOG too (0.4 pitch = 4000 pls at 1 kHz) and the ramps
    assert lower <= run.time_s <= lower + 4.0 + 1.0


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("case", PASSING)
def test_each_axis_homes_no_faster_than_its_sequence_allows(case: str, axis: str) -> None:
    run = homing(case)
    assert run.axis_homed_s[axis] >= axis_lower_bound_s(case, axis)


@pytest.mark.parametrize("case", PASSING)
def test_x_runs_to_the_rear_limit_before_its_zero_return(case: str) -> None:
    # the paper's section 3: DPLSY D0 D10 Y000 to the rear limit first, whatever the start
    assert homing(case).max_x_mm > X_REAR_LIMIT_MM


@pytest.mark.parametrize("case", PASSING)
def test_each_zero_return_pulses_its_clear_signal_for_20_ms(case: str) -> None:
    # DSZR's clear output Y004/Y005/Y006 and the 1PG's CLR, each one 20 ms pulse (R)
    scans = CLEAR_PULSE_MS * 1_000_000 // SCAN_NS
    assert homing(case).clear_on_ms == dict.fromkeys(AXES, scans)


# ---- the hard cases: w beyond its DOG, x/y/z starting on a limit switch --------------
def test_w_homes_from_beyond_its_dog() -> None:
    start = dict(QUICK, w=START["beyond"]["w"])
    run = home_and_watch(make_cell(start), max_s=12.0, until_axis="w")
    assert "w" in run.axis_homed_s
    assert abs(run.cell.encoder_in_command_pulses("w")) <= Z_PHASE_TOLERANCE_PLS


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_homing_from_the_far_limit(axis: str) -> None:
    cell = make_cell(dict(QUICK, **{axis: START["far"][axis]}))
    cell.step(2)
    if flag(cell, "st_alarm"):
        reset(cell)  # what an HMI does first
    command(cell, "cmd_home")
    cell.step(3)
    assert flag(cell, "st_homing"), f"homing refused: alarm code {cell.memory.d[30]:#x}"
    run = home_and_watch(cell, max_s=25.0)
    assert homed(run.cell)
    assert abs(run.cell.encoder_in_command_pulses(axis)) <= Z_PHASE_TOLERANCE_PLS
