"""The shipped program protects itself from what a client writes (issue 13 item 5).

Writes land between two scans, as the Modbus face applies them at END. The three reproductions
of the issue: forcing st_homed (M20) let an un-homed robot move; D0 := 0 made the next homing
hang for good; D8340 := 400000 sent the next move into the front limit. And the watchdogs:
homing or a move without progress for contract.WATCHDOG_S stops with its own alarm bit.
"""

from __future__ import annotations

import pytest

from cellspec.devices import s32_to_words
from emulator.cell import Cell
from hmi.client import PlcAlarmError
from protocols import contract
from tests.helpers.cell import (
    QUICK,
    alarm_code,
    command,
    encoders,
    flag,
    homed_cell,
    make_cell,
    positions,
    reset,
    run,
    set_move,
)
from tests.helpers.plc import plc_home, plc_move, with_plc

BIT_NOT_HOMED = 1 << 5
BIT_HOMING_WATCHDOG = 1 << 12
BIT_MOVE_WATCHDOG = 1 << 13
BIT_CURRENT_VALUE = 1 << 14
SCANS_PER_S = 1_000  # 1 ms scan (tests/helpers/cell.py)
X_FRONT_LIMIT_PLS = -2_500  # -5 mm at 500 pls/mm (tests/helpers/cell.py)


def _write_bit(cell: Cell, name: str, value: bool) -> None:
    ref = contract.BY_NAME[name].ref
    cell.memory.set_bit(ref.kind, ref.index, value)


def _write_s32(cell: Cell, d: int, value: int) -> None:
    lo, hi = s32_to_words(value)
    cell.memory.d[d], cell.memory.d[d + 1] = lo, hi


def test_forcing_st_homed_does_not_let_an_unhomed_robot_move() -> None:
    cell = make_cell(QUICK)
    cell.step(5)
    assert not flag(cell, "st_homed")
    _write_bit(cell, "st_homed", True)  # FC05 on coil 20
    cell.step(1)
    assert not flag(cell, "st_homed"), "the status bit is the program's copy, rewritten"
    before = encoders(cell)
    _write_bit(cell, "st_homed", True)  # forced again, right before the move
    set_move(cell, (20_000, 0, 0, 0), (10_000, 0, 0, 0))
    cell.step(500)
    assert alarm_code(cell) == BIT_NOT_HOMED
    assert not flag(cell, "st_moving") and not flag(cell, "st_homed")
    assert encoders(cell) == pytest.approx(before, abs=0.5)


def test_homing_after_d0_and_the_zero_return_speeds_were_zeroed_still_ends() -> None:
    cell = make_cell(QUICK)
    cell.step(5)
    mem = cell.memory
    _write_s32(cell, 0, 0)  # FC06 D0 := 0: the DPLSY run to the rear limit at 0 Hz
    for base in (8340, 8350, 8360):
        mem.d[base + 5] = 0  # creep speed
        _write_s32(cell, base + 6, 0)  # zero-return speed
        mem.d[base + 8] = 0x7FFF  # acceleration time
    cell.step(2)
    plc_home(cell, timeout_s=60.0)
    assert positions(cell) == (0, 0, 0, 0) and alarm_code(cell) == 0
    assert cell.memory.get_s32("D", 0) == 50_000  # the program's own value again


def test_a_written_current_value_loses_the_reference_and_the_next_move_is_refused() -> None:
    cell = homed_cell()
    cell.step(5)
    _write_s32(cell, 8340, 400_000)  # FC10 D8340-D8341 := 400000 on the idle x output
    cell.step(2)
    assert alarm_code(cell) & BIT_CURRENT_VALUE
    assert not flag(cell, "st_homed")
    before = encoders(cell)
    set_move(cell, (0, 0, 0, 0), (100_000, 0, 0, 0))  # "back to 0": 800 mm toward the front
    cell.step(500)
    assert not flag(cell, "st_moving")
    assert encoders(cell) == pytest.approx(before, abs=0.5), "nothing ran toward the limit"
    assert not cell.memory.x[0o6], "the front limit switch stays OFF"
    reset(cell)
    assert alarm_code(cell) == 0
    plc_home(cell, timeout_s=60.0)
    plc_move(cell, (10_000, 0, 0, 0), (20_000, 0, 0, 0))
    assert positions(cell)[0] > X_FRONT_LIMIT_PLS


def test_a_target_written_between_acceptance_and_start_is_undone() -> None:
    cell = homed_cell()
    set_move(cell, (10_000, 0, 0, 0), (20_000, 0, 0, 0))
    written: list[int] = []

    def at_end() -> None:  # a Modbus write at END of the scan that accepts the move
        if flag(cell, "st_moving") or written:
            return
        written.append(cell.memory.get_s32("D", 100))
        _write_s32(cell, 100, contract.TARGET_LIMIT_PLS)  # past the rear limit

    cell.end_services.append(at_end)
    run(cell, lambda c: flag(c, "st_move_done"), 5 * SCANS_PER_S)
    assert written == [10_000]
    assert positions(cell) == (10_000, 0, 0, 0) and alarm_code(cell) == 0


def test_moves_and_homing_do_not_trip_the_current_value_check() -> None:
    cell = homed_cell()
    plc_move(cell, (50_000, 30_000, -20_000, 5_000), (100_000, 60_000, 40_000, 10_000))
    plc_home(cell)
    assert alarm_code(cell) == 0


def test_homing_without_progress_stops_with_the_homing_watchdog_bit() -> None:
    cell = homed_cell()
    cell.step(5)
    # a client writes the program's own homing state (M461: a fault, docs/register-map.md):
    # "homing" with no axis homing, nothing moves
    cell.memory.m[461] = 1
    cell.step(1)
    assert flag(cell, "st_homing")
    n = run(cell, lambda c: bool(alarm_code(c)), 5 * SCANS_PER_S)
    assert alarm_code(cell) == BIT_HOMING_WATCHDOG
    assert contract.WATCHDOG_S * SCANS_PER_S <= n <= (contract.WATCHDOG_S + 0.2) * SCANS_PER_S
    cell.step(2)
    assert not flag(cell, "st_homing") and not flag(cell, "st_homed")
    reset(cell)
    plc_home(cell)
    assert alarm_code(cell) == 0 and flag(cell, "st_homed")


def test_a_move_that_stops_short_of_in_position_stops_with_the_move_watchdog_bit() -> None:
    # x blocked on a short slow move: the PLC's pulses end, the drive's droop (1000 pulses)
    # stays outside its in-position range and far below its error-excessive level, so INP
    # never comes and no drive alarm either: only the watchdog sees the move stalled
    cell = homed_cell()
    cell.drives["x"].set_blocked(True)
    with pytest.raises(PlcAlarmError, match="move watchdog"):
        with_plc(cell, lambda plc: plc.move((1_000, 0, 0, 0), (2_000, 0, 0, 0), timeout_s=30))
    assert alarm_code(cell) == BIT_MOVE_WATCHDOG
    cell.step(2)
    assert not flag(cell, "st_moving") and not flag(cell, "st_move_done")
    assert flag(cell, "st_homed"), "the move watchdog keeps the reference"
    cell.drives["x"].set_blocked(False)
    reset(cell)
    plc_move(cell, (2_000, 0, 0, 0), (2_000, 0, 0, 0))


def test_the_slowest_move_is_not_a_stall() -> None:
    cell = homed_cell()
    plc_move(cell, (30, 0, 0, -30), (contract.FREQ_MIN_HZ, 0, 0, contract.FREQ_MIN_HZ))
    assert alarm_code(cell) == 0


def test_without_a_lease_a_command_bit_is_taken_as_before() -> None:
    cell = homed_cell()
    command(cell, "cmd_grip")
    cell.step(300)
    assert flag(cell, "st_gripped") and alarm_code(cell) == 0
