"""Commands the program refuses say so: an alarm bit, never a silently dropped command."""

from __future__ import annotations

from emulator.cell import Cell
from tests.helpers.cell import alarm_code, command, flag, homed_cell
from tests.helpers.plc import with_plc

BIT_BUSY = 1 << 9  # contract.ALARM_BITS[9]


def _start_long_move(cell: Cell) -> None:
    mem = cell.memory
    mem.set_s32("D", 100, 200_000)  # x target: 400 mm at 500 pls/mm, 2 s at 100 kHz
    mem.set_s32("D", 200, 100_000)
    command(cell, "cmd_move")
    cell.step(5)
    assert flag(cell, "st_moving")


def test_a_second_move_while_moving_is_refused_with_bit_9_and_stops_motion() -> None:
    cell = homed_cell()
    _start_long_move(cell)
    command(cell, "cmd_move")
    cell.step(2)
    assert not flag(cell, "cmd_move"), "the command bit is taken (cleared) even when refused"
    assert alarm_code(cell) & BIT_BUSY
    assert flag(cell, "st_alarm")
    cell.step(400)  # the alarm ends the move: decelerating, at most 100 ms from 100 kHz
    assert not flag(cell, "st_moving")
    assert not cell.memory.m[8340], "Y000 still busy after the alarm"


def test_home_while_moving_is_refused_with_bit_9_and_homing_clears_it() -> None:
    cell = homed_cell()
    _start_long_move(cell)
    command(cell, "cmd_home")
    cell.step(2)
    assert alarm_code(cell) & BIT_BUSY
    assert not flag(cell, "st_homing")
    cell.step(400)
    with_plc(cell, lambda plc: plc.home())  # bit 9 does not block homing, and homing clears it
    assert alarm_code(cell) & BIT_BUSY == 0
    assert flag(cell, "st_homed")
