"""Faults at cell level: a blocked axis (AL.52), a too-fast command input (AL.35), the
emergency stop; each must reach the PLC as the register contract says and stop the motion.

Expected values: MR-J4-A AL.52 at a droop beyond PC43 = 3 revolutions (30,000 command pulses
at PA05 = 10000), AL.35 once the line frequency exceeds max_input_pps, the contract's alarm
bits (0-3 drive x, y, z, w; 5 not homed; 6 emergency stop), the program's decel time (100 ms).
"""

from __future__ import annotations

import pytest

from emulator.cell import Cell
from emulator.drive.mrj4a import AL_COMMAND_FREQUENCY, AL_ERROR_EXCESSIVE, DriveState
from hmi.linkage import link
from tests.helpers.cell import (
    AXES,
    CLEAR_PULSE_MS,
    PA10_PLS,
    PC43_REV,
    PULSES_PER_REV,
    QUICK,
    RD_DELAY_MS,
    alarm_code,
    command,
    current_values,
    encoders,
    flag,
    homed,
    homed_cell,
    link_freqs,
    make_cell,
    move,
    positions,
    reset,
    run,
    set_move,
)

ESTOP_BIT = 1 << 6
NOT_HOMED_BIT = 1 << 5
Y_SERVO_ON = 0o13
HOMING_OFFSET_PLS = 2.1  # where homing left each joint (test_cell_homing)


def axis_busy(cell: Cell, axis: str) -> bool:
    if axis == "w":
        return not cell.pg.read_bfm(28) & 1  # BFM#28 b0 READY
    return bool(cell.memory.m[{"x": 8340, "z": 8350, "y": 8360}[axis]])


def live_positions(cell: Cell) -> tuple[int, int, int, int]:
    """The current values themselves (D110-D117 are their copy from the last program scan)."""
    x, y, z = current_values(cell)
    return (x, y, z, cell.pg.current_address())


def one_axis(axis: str, value: int) -> tuple[int, int, int, int]:
    v = [0, 0, 0, 0]
    v[AXES.index(axis)] = value
    return (v[0], v[1], v[2], v[3])


# ---- AL.52: a blocked axis --------------------------------------------------------------
@pytest.mark.parametrize("axis", AXES)
def test_blocked_axis_raises_al52_stops_and_needs_homing(axis: str) -> None:
    k = AXES.index(axis)
    cell = homed_cell()
    set_move(cell, one_axis(axis, 100_000), one_axis(axis, 50_000))
    cell.step(300)  # at 50 kHz by now (ramp 50 ms)
    drive = cell.drives[axis]
    drive.set_blocked(True)  # a crash: the shaft is locked where it is
    blocked_at = cell.encoder_in_command_pulses(axis)
    run(cell, lambda c: flag(c, "st_alarm"), 2_000)
    assert flag(cell, "st_alarm")
    assert drive.alarm == AL_ERROR_EXCESSIVE
    assert alarm_code(cell) == 1 << k  # only this axis's drive-alarm bit
    # The drive alarms when the command is 3 rev ahead of the locked shaft; the PLC sees ALM
    # at the next input refresh, while at most one more scan of pulses (50 at 50 kHz) went out.
    ahead = positions(cell)[k] - blocked_at
    limit = PC43_REV * PULSES_PER_REV
    assert limit - HOMING_OFFSET_PLS < ahead <= limit + 50 + HOMING_OFFSET_PLS
    assert not flag(cell, "st_homed")  # a drive alarm loses the reference
    assert not flag(cell, "st_moving")
    # the output decelerates to a stop within the 100 ms decel time
    stopped_after = run(cell, lambda c: not axis_busy(c, axis), 200)
    assert stopped_after <= 100 + 2
    at_stop = live_positions(cell)
    cell.step(50)
    assert live_positions(cell) == at_stop
    assert drive.state is DriveState.ALARM
    # unblock and reset: RES reaches the drives, the alarm clears, homing is required again
    drive.set_blocked(False)
    res = reset(cell)
    assert any(res) and not flag(cell, "st_alarm") and alarm_code(cell) == 0
    assert drive.alarm is None and drive.state is DriveState.SERVO_ON
    assert not flag(cell, "st_homed")
    command(cell, "cmd_move")
    cell.step(3)
    assert alarm_code(cell) == NOT_HOMED_BIT


# ---- AL.35: the command input too fast for the drive ------------------------------------
def test_al35_when_a_move_outruns_max_input_pps() -> None:
    cell = make_cell(QUICK, "[drives.x]\nmax_input_pps = 60000\n")
    assert cell.drives["x"].params.max_input_pps == 60_000
    command(cell, "cmd_home")
    run(cell, homed, 30_000)  # homing runs at 50 kHz: within the limit
    assert homed(cell) and alarm_code(cell) == 0
    set_move(cell, (200_000, 0, 0, 0), (80_000, 0, 0, 0))
    seen_after = run(cell, lambda c: flag(c, "st_alarm"), 1_000)
    assert cell.drives["x"].alarm == AL_COMMAND_FREQUENCY
    assert alarm_code(cell) == 1  # bit 0: x drive alarm
    # ramp to 80 kHz in 100 ms: an interval carries > 60 pulses from 60/80 × 100 = 75 ms on
    # (interval k has 0.4·(2k − 1) pulses: k = 76); accept + start take 2 scans, ALM 1 more
    assert 76 <= seen_after <= 76 + 4
    run(cell, lambda c: not c.memory.m[8340], 200)
    res = reset(cell)  # the pulses stopped: the cause is gone
    assert any(res) and alarm_code(cell) == 0 and cell.drives["x"].alarm is None


def test_al35_during_homing_when_the_limit_is_below_the_dplsy_speed() -> None:
    cell = make_cell(QUICK, "[drives.x]\nmax_input_pps = 40000\n")
    run(cell, lambda c: flag(c, "st_servo_ready"), 200)  # AL.35 is checked with RD on only
    command(cell, "cmd_home")  # DPLSY at 50 kHz: 50 pulses per 1 ms interval > 40
    seen_after = run(cell, lambda c: flag(c, "st_alarm"), 100)
    assert seen_after <= 4
    assert cell.drives["x"].alarm == AL_COMMAND_FREQUENCY
    assert alarm_code(cell) & 1 and not flag(cell, "st_homing") and not flag(cell, "st_homed")


# ---- emergency stop ---------------------------------------------------------------------
TARGET = (200_000, -60_000, 50_000, 60_000)


def _moving_cell() -> Cell:
    cell = homed_cell()
    lm = link(positions(cell), TARGET)
    set_move(cell, TARGET, link_freqs(lm))
    cell.step(500)
    assert flag(cell, "st_moving")
    return cell


def test_estop_stops_the_pulses_and_the_servos_and_reset_clears_it() -> None:
    cell = _moving_cell()
    cell.press_estop()
    cell.step(1)
    mem = cell.memory
    assert mem.m[8349] and mem.m[8359] and mem.m[8369]  # immediate pulse stop, Y000-Y002
    assert flag(cell, "st_estop") and alarm_code(cell) & ESTOP_BIT
    assert not mem.y[Y_SERVO_ON]
    frozen = current_values(cell)
    cell.step(20)
    assert current_values(cell) == frozen  # no pulse after the stop
    assert all(d.state is DriveState.FORCED_STOP for d in cell.drives.values())  # EM2 open
    assert not flag(cell, "st_servo_ready") and not flag(cell, "st_moving")
    run(cell, lambda c: not axis_busy(c, "w"), 200)  # the 1PG's STOP decelerates
    assert not axis_busy(cell, "w")
    cell.press_estop(False)
    cell.step(5)
    assert flag(cell, "st_estop")  # held until reset
    res = reset(cell)
    assert any(res) and alarm_code(cell) == 0 and not flag(cell, "st_estop")
    cell.step(2)
    assert mem.y[Y_SERVO_ON] and not flag(cell, "st_servo_ready")  # RD comes after SON's delay
    assert run(cell, lambda c: flag(c, "st_servo_ready"), RD_DELAY_MS + 1) < RD_DELAY_MS + 1
    assert all(d.state is DriveState.SERVO_ON for d in cell.drives.values())


def test_software_estop_drops_servo_on_until_reset() -> None:
    cell = homed_cell()
    command(cell, "cmd_estop")
    cell.step(2)
    assert flag(cell, "st_estop") and alarm_code(cell) == ESTOP_BIT
    assert not cell.memory.y[Y_SERVO_ON]
    assert all(d.state is DriveState.READY for d in cell.drives.values())  # SON off, EM2 closed
    res = reset(cell)
    assert any(res) and alarm_code(cell) == 0
    cell.step(2)
    assert cell.memory.y[Y_SERVO_ON] and not flag(cell, "st_servo_ready")
    assert run(cell, lambda c: flag(c, "st_servo_ready"), RD_DELAY_MS + 1) < RD_DELAY_MS + 1
    assert all(d.state is DriveState.SERVO_ON for d in cell.drives.values())


def test_after_an_estop_mid_move_the_next_move_lands_or_homing_is_required() -> None:
    cell = _moving_cell()
    cell.press_estop()
    cell.step(300)
    cell.press_estop(False)
    cell.step(CLEAR_PULSE_MS)
    reset(cell)
    if not flag(cell, "st_homed"):
        return  # homing required: the HMI cannot be misled
    back = (100_000, -30_000, 25_000, 30_000)
    lm = link(positions(cell), back)
    move(cell, back, link_freqs(lm), max_s=5.0)
    cell.step(500)
    for axis, enc, target in zip(AXES, encoders(cell), back, strict=True):
        assert abs(enc - target) <= PA10_PLS, axis
