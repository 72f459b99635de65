"""The fault hooks the outside world reaches (protocols/faults.py), in lockstep on the real cell:
an encoder error (AL.20, held while the encoder is broken), a drive alarm raised from outside,
a stuck switch, pulses lost on a pulse line.

Expected values: the register contract's alarm bits (docs/register-map.md: 0-3 drive x, y, z,
w; 4 limit switch outside homing), MR-J4-A AL.99 with a stroke end open, a drive that counts
only the pulses it received (the PLC's current value counts the ones it sent).
"""

from __future__ import annotations

import pytest

from cellspec.errors import StateError
from emulator.drive.mrj4a import WARN_STROKE_END, DriveState
from emulator.drive.params import AL_ENCODER
from tests.helpers.cell import (
    AXES,
    alarm_code,
    encoders,
    flag,
    homed_cell,
    move,
    positions,
    reset,
    run,
    set_move,
)

LIMIT_BIT = 1 << 4
UNDERVOLTAGE = 0x10  # AL.10, any code the drive can show


def one_axis(axis: str, value: int) -> tuple[int, int, int, int]:
    v = [0, 0, 0, 0]
    v[AXES.index(axis)] = value
    return (v[0], v[1], v[2], v[3])


@pytest.mark.parametrize("axis", AXES)
def test_encoder_error_alarms_stops_the_axis_and_holds_until_mended(axis: str) -> None:
    k = AXES.index(axis)
    cell = homed_cell()
    drive = cell.drives[axis]
    set_move(cell, one_axis(axis, 100_000), one_axis(axis, 20_000))
    cell.step(300)
    drive.set_encoder_error(True)
    assert drive.state is DriveState.ALARM and drive.alarm == AL_ENCODER
    run(cell, lambda c: flag(c, "st_alarm"), 50)
    assert alarm_code(cell) == 1 << k
    cell.step(500)  # the PLC stopped the move; the motor coasted to rest
    stopped_at = encoders(cell)[k]
    cell.step(200)
    assert encoders(cell)[k] == stopped_at
    assert not flag(cell, "st_moving")
    reset(cell)  # the encoder still does not answer: the alarm stays
    cell.step(5)
    assert drive.alarm == AL_ENCODER and alarm_code(cell) & (1 << k)
    cell.power_off()
    cell.step(10)
    cell.power_on()
    cell.step(10)
    assert drive.alarm == AL_ENCODER  # back after power-on
    drive.set_encoder_error(False)
    reset(cell)
    assert drive.alarm is None and alarm_code(cell) == 0 and drive.state is DriveState.SERVO_ON


def test_a_drive_alarm_from_outside_reaches_the_plc_and_reset_clears_it() -> None:
    cell = homed_cell()
    cell.drives["z"].raise_alarm(UNDERVOLTAGE)
    run(cell, lambda c: flag(c, "st_alarm"), 50)
    assert alarm_code(cell) == 1 << 2 and cell.drives["z"].alarm == UNDERVOLTAGE
    reset(cell)
    assert alarm_code(cell) == 0 and cell.drives["z"].alarm is None
    cell.power_off()
    with pytest.raises(StateError, match="drive z: raise_alarm: the drive is not powered"):
        cell.drives["z"].raise_alarm(UNDERVOLTAGE)


def test_a_stuck_limit_switch_shows_on_the_input_and_the_drive_then_frees() -> None:
    cell = homed_cell()
    cell.robot.stick_switch("x", "limit_max", True)  # x rear limit, though x is at 0 mm
    cell.step(5)
    assert cell.memory.x[cell.io.inputs["x_rear_limit"].index]
    assert cell.drives["x"].warning == WARN_STROKE_END  # LSP open
    assert alarm_code(cell) & LIMIT_BIT
    cell.robot.stick_switch("x", "limit_max", None)
    cell.step(5)
    assert not cell.memory.x[cell.io.inputs["x_rear_limit"].index]
    assert cell.drives["x"].warning is None
    reset(cell)
    assert alarm_code(cell) == 0


def test_a_dog_stuck_on_is_seen_as_on_off_the_dog() -> None:
    cell = homed_cell()
    dog = cell.io.inputs["y_dog"].index
    cell.step(1)
    assert not cell.memory.x[dog]  # homing left y past its DOG's rear end
    cell.robot.stick_switch("y", "dog", True)
    cell.step(1)
    assert cell.memory.x[dog]
    cell.robot.stick_switch("y", "dog", None)
    cell.step(1)
    assert not cell.memory.x[dog]
    with pytest.raises(StateError, match="robot: no switch y_door"):
        cell.robot.stick_switch("y", "door", True)


@pytest.mark.parametrize("axis", AXES)
def test_lost_pulses_leave_the_encoder_short_by_exactly_that_many(axis: str) -> None:
    k = AXES.index(axis)
    cell = homed_cell()
    start = positions(cell)[k]
    start_enc = encoders(cell)[k]
    cell.line_faults.lose(axis, 777)
    target = list(positions(cell))
    target[k] = start + 20_000
    freqs = one_axis(axis, 20_000)
    move(cell, tuple(target), freqs, max_s=5.0)
    cell.step(500)  # settled: INP turns ON within PA10, the loop goes on to droop 0
    assert positions(cell)[k] == start + 20_000  # the PLC sent them all
    assert encoders(cell)[k] - start_enc == pytest.approx(20_000 - 777, abs=0.01)
    assert flag(cell, "st_in_position")  # the drive's own droop is 0: INP is ON
    assert cell.line_faults.lost_pls[axis] == 777 and not cell.line_faults.pending_pls
    with pytest.raises(StateError, match="pulses=0 must be a whole number"):
        cell.line_faults.lose(axis, 0)
