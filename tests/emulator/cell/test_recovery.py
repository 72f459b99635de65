"""The register map's recovery table (contract.RECOVERY), row by row, on the cell.

Each test makes the alarm the way a HIL user would (a blocked axis, a limit switch, the
emergency stop, a corrupted 1PG parameter, a refused command), then does what the row says
and checks the row's claim: which bits went, whether st_homed survived.
"""

from __future__ import annotations

from emulator.pulse_unit.bfm import BFM_PARAMETERS
from protocols import contract
from tests.helpers.cell import (
    alarm_code,
    flag,
    homed_cell,
    positions,
    reset,
    run,
    set_move,
)
from tests.helpers.plc import plc_home, plc_move

X_REAR_LIMIT_PLS = 502_500  # 1005 mm at 500 pls/mm (tests/helpers/cell.py)
PLS_DIR_ONLY = 0x0100  # BFM#3 as the program sets it: b8 PLS/DIR
UNIT_SYSTEM_MECHANICAL = 0x0001  # BFM#3 b1-b0 = 1: a unit system the model refuses (error)


def row(bit: int) -> contract.Recovery:
    return next(r for r in contract.RECOVERY if bit in r.bits)


def test_every_alarm_bit_has_exactly_one_recovery_row() -> None:
    bits = [b for r in contract.RECOVERY for b in r.bits]
    assert sorted(bits) == sorted(contract.ALARM_BITS)


def test_a_drive_alarm_needs_reset_then_homing() -> None:
    cell = homed_cell()
    set_move(cell, (0, 100_000, 0, 0), (0, 50_000, 0, 0))
    cell.step(300)
    cell.drives["y"].set_blocked(True)
    run(cell, lambda c: flag(c, "st_alarm"), 2_000)
    assert alarm_code(cell) == 1 << 1
    cell.step(200)
    cell.drives["y"].set_blocked(False)
    reset(cell)
    assert alarm_code(cell) == 0
    assert flag(cell, "st_homed") is not row(1).needs_homing
    plc_home(cell)
    assert alarm_code(cell) == 0 and flag(cell, "st_homed")


def test_the_emergency_stop_needs_release_reset_then_homing() -> None:
    cell = homed_cell()
    cell.press_estop()
    cell.step(5)
    assert alarm_code(cell) == 1 << 6
    reset(cell)
    cell.step(2)
    assert alarm_code(cell) == 1 << 6, "reset does not clear a pressed emergency stop"
    cell.press_estop(False)
    reset(cell)
    assert alarm_code(cell) == 0
    assert flag(cell, "st_homed") is not row(6).needs_homing
    plc_home(cell)
    assert flag(cell, "st_homed")


def test_a_limit_switch_hit_needs_homing() -> None:
    # the limit is also the drive's stroke end (LSP): the drive drops its droop there, so the
    # current value no longer matches the joint and st_homed must go
    cell = homed_cell()
    set_move(cell, (X_REAR_LIMIT_PLS + 20_000, 0, 0, 0), (50_000, 0, 0, 0))
    run(cell, lambda c: flag(c, "st_alarm"), 20_000)
    assert alarm_code(cell) & (1 << 4)
    assert not flag(cell, "st_homed")
    cell.step(300)
    assert cell.memory.x[0o7]  # the axis stands on the rear limit (the stroke end stopped it)
    reset(cell)
    cell.step(2)
    assert alarm_code(cell) == 1 << 4  # reset alone: the switch is still ON
    assert flag(cell, "st_homed") is not row(4).needs_homing
    plc_home(cell)
    assert alarm_code(cell) == 0 and positions(cell) == (0, 0, 0, 0)


def test_a_1pg_error_clears_with_reset_and_keeps_the_reference() -> None:
    cell = homed_cell()
    cell.pg.write_bfm(BFM_PARAMETERS, PLS_DIR_ONLY | UNIT_SYSTEM_MECHANICAL)  # a corrupted BFM
    set_move(cell, (0, 0, 0, 5_000), (0, 0, 0, 20_000))
    cell.step(5)
    assert alarm_code(cell) == 1 << 8
    cell.pg.write_bfm(BFM_PARAMETERS, PLS_DIR_ONLY)
    reset(cell)
    assert alarm_code(cell) == 0
    assert flag(cell, "st_homed") is not row(8).needs_homing
    plc_move(cell, (0, 0, 0, 5_000), (0, 0, 0, 20_000))


def test_a_refusal_goes_with_reset_and_keeps_the_reference() -> None:
    cell = homed_cell()
    set_move(cell, (0, 0, 0, 5_000), (0, 0, 0, 0))  # w asked to move at 0 Hz
    cell.step(3)
    assert alarm_code(cell) == 1 << 10
    reset(cell)
    assert alarm_code(cell) == 0
    assert flag(cell, "st_homed") is not row(10).needs_homing
