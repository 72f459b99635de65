"""RD in the cell: the drives report ready a delay after SON (docs/hardware.md#mr-j4-a RD, R),
the PLC sees it on X025 (RD of the four drives in series) and in st_servo_ready, and command
pulses sent before it are lost: homing, which ends on the sensors, still lands; a move, which
the program only starts homed, loses none.

Expected values: the scan order of docs/cell.md (Y is final at END; the drives take it for the
next field interval; the X image of the next scan shows what they output), RD_DELAY_MS = 100
(one interval per 1 ms scan), and DPLSY at D0 = 50 kHz for the run to the x rear limit (no
ramp: docs/hardware.md#positioning-instructions PLSY), 50 pulses per interval.
"""

from __future__ import annotations

from emulator.cell import Cell
from tests.helpers.cell import (
    AXES,
    DPLSY_HZ,
    QUICK,
    RD_DELAY_MS,
    command,
    flag,
    homed,
    make_cell,
    move,
    positions,
    run,
)

X_SERVO_READY = 0o25
Y_SERVO_ON = 0o13


def lost(cell: Cell) -> dict[str, int]:
    return {a: cell.drives[a].lost_command_pls for a in AXES}


def test_rd_reaches_the_plc_100_scans_after_son() -> None:
    cell = make_cell(QUICK)
    cell.step(1)  # scan 0 puts SON out at its END; the drives take it in field interval 0
    assert cell.memory.y[Y_SERVO_ON] and not cell.memory.x[X_SERVO_READY]
    # RD at the end of interval 99 (the 100th), in the X image of scan 100
    scans = run(cell, lambda c: bool(c.memory.x[X_SERVO_READY]), 2 * RD_DELAY_MS)
    assert scans == RD_DELAY_MS
    assert flag(cell, "st_servo_ready")
    assert lost(cell) == {a: 0 for a in AXES}  # nothing was sent


def test_homing_started_before_rd_lands_and_a_move_after_it_loses_no_pulse() -> None:
    cell = make_cell(QUICK)
    command(cell, "cmd_home")  # at once, as the HMI does: the program does not wait for RD
    run(cell, lambda c: flag(c, "st_servo_ready"), 2 * RD_DELAY_MS)
    before_rd = lost(cell)
    # x ran DPLSY toward its rear limit from scan 0: the 100 intervals before RD are lost
    assert before_rd["x"] == DPLSY_HZ * RD_DELAY_MS // 1000
    run(cell, homed, 30_000)
    assert homed(cell) and positions(cell) == (0, 0, 0, 0)
    assert lost(cell) == before_rd  # nothing lost once RD was on
    move(cell, (100_000, -40_000, 30_000, 24_000), (50_000, 20_000, 15_000, 12_000), max_s=10.0)
    assert positions(cell) == (100_000, -40_000, 30_000, 24_000)
    assert lost(cell) == before_rd
