"""The status bits stay true after the first operation: a second homing homes every axis again,
a second wrist move is done only when the wrist arrived, a stop stops the wrist too.

(Issue 9, defects 1 and 2: the FX2N-1PG's status bits BFM#28 b2 "zero return done" and b5
"positioning done" stay ON from the previous operation until the unit takes the next one, and
the program reads them with FROM before its TO has sent the start.)

Expected values by hand: w has 10000 pls/rev × 30 (reducer) / 360° = 833.3 pls per degree, the
program's 1PG speed for a w-only move is the commanded frequency (BFM#19), the 1PG's ramp is
100 ms (BFM#15); after a zero return every joint sits on its Z phase (joint 0) within two creep
pulses (test_homing's tolerance); at move done every encoder is within PA10 = 100 pulses.
"""

from __future__ import annotations

from emulator.cell import Cell
from tests.helpers.cell import (
    AXES,
    PA10_PLS,
    SCAN_NS,
    alarm_code,
    command,
    encoders,
    flag,
    homed,
    homed_cell,
    move_finished,
    positions,
    reset,
    run,
    set_move,
)
from tests.helpers.plc import plc_home, plc_move

Z_PHASE_TOLERANCE_PLS = 2.1  # test_homing: two scans of creep at 1 kHz, + float margin
W_HZ = 50_000
W_AWAY = (0, 0, 0, -20_000)  # -24° : on the wrist's half-travel DOG (it covers the - side)
W_ONLY = (0, 0, 0, W_HZ)


def _assert_every_joint_at_its_origin(cell: Cell) -> None:
    assert positions(cell) == (0, 0, 0, 0)
    cell.step(200)  # the clear signals dropped the droop; let the loops settle
    for axis, enc in zip(AXES, encoders(cell), strict=True):
        assert abs(enc) <= Z_PHASE_TOLERANCE_PLS, f"{axis} stands at {enc:.1f} pls, not at 0"


def test_a_second_homing_after_a_wrist_move_homes_the_wrist_again() -> None:
    cell = homed_cell()
    plc_move(cell, W_AWAY, W_ONLY)
    assert abs(encoders(cell)[3] - W_AWAY[3]) <= PA10_PLS
    plc_home(cell)
    _assert_every_joint_at_its_origin(cell)
    assert not flag(cell, "st_move_done"), "the last move's target no longer holds"


def test_a_second_homing_with_every_axis_already_at_its_origin_keeps_them_there() -> None:
    # y and z stand on their DOGs a hair past the Z phase: DSZR must not take the next one
    cell = homed_cell()
    plc_home(cell)
    _assert_every_joint_at_its_origin(cell)


def test_homing_after_an_estop_during_a_wrist_move_homes_the_wrist() -> None:
    cell = homed_cell()
    set_move(cell, W_AWAY, W_ONLY)
    cell.step(300)  # the wrist is on its way
    cell.press_estop()
    cell.step(300)
    cell.press_estop(False)
    reset(cell)
    assert alarm_code(cell) == 0
    plc_home(cell)
    _assert_every_joint_at_its_origin(cell)


def test_a_second_wrist_only_move_is_done_only_when_the_wrist_arrived() -> None:
    cell = homed_cell()
    plc_move(cell, W_AWAY, W_ONLY)
    target = (0, 0, 0, 20_000)
    set_move(cell, target, W_ONLY)
    t0 = cell.now_ns
    saw_moving = False
    for _ in range(5_000):
        cell.step(1)
        saw_moving |= flag(cell, "st_moving")
        if move_finished(cell):
            break
    assert move_finished(cell)
    assert saw_moving
    assert positions(cell) == target
    assert abs(encoders(cell)[3] - target[3]) <= PA10_PLS
    # 40,000 pulses at no more than 50 kHz: 0.8 s at least
    assert cell.now_ns - t0 >= 40_000 * 1_000_000_000 // W_HZ


def test_a_wrist_move_to_where_it_stands_is_done_at_once() -> None:
    cell = homed_cell()
    plc_move(cell, W_AWAY, W_ONLY)
    set_move(cell, W_AWAY, W_ONLY)
    scans = run(cell, move_finished, 20)
    assert move_finished(cell) and scans < 20
    assert positions(cell) == W_AWAY and alarm_code(cell) == 0


def test_cmd_stop_stops_the_wrist_too() -> None:
    cell = homed_cell()
    set_move(cell, (0, 0, 0, 200_000), W_ONLY)  # 4 s at 50 kHz
    cell.step(500)
    assert flag(cell, "st_moving")
    command(cell, "cmd_stop")
    cell.step(2)
    assert not flag(cell, "st_moving") and not flag(cell, "st_move_done")
    # the 1PG decelerates over at most its 100 ms ramp (BFM#15)
    cell.step(100_000_000 // SCAN_NS + 5)
    assert cell.pg.read_bfm(28) & 1, "the 1PG is still busy (BFM#28 b0 READY OFF)"
    cell.step(500)  # the motor catches up its droop
    stopped = encoders(cell)[3]
    cell.step(500)
    assert abs(encoders(cell)[3] - stopped) < 1.0
    assert stopped < 200_000 - 10_000, "the wrist ran on to its target"
    plc_home(cell)  # and the next homing still works from there
    assert homed(cell)
