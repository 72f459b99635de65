"""RD in the cell: the drives report ready a delay after SON (docs/hardware.md#mr-j4-a RD, R),
the PLC sees it on X025 (RD of the four drives in series) and in st_servo_ready. Pulses sent
before RD would be lost (tests/emulator/drive/test_mrj4a_rules.py), so the shipped program takes
a homing command at once but starts its phases only once RD is on: nothing is lost.

Expected values: the scan order of docs/cell.md (Y is final at END; the drives take it for the
next field interval; the X image of the next scan shows what they output) and RD_DELAY_MS = 100
(one interval per 1 ms scan).
"""

from __future__ import annotations

from emulator.cell import Cell
from tests.helpers.cell import (
    AXES,
    QUICK,
    RD_DELAY_MS,
    command,
    current_values,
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


def test_homing_sent_before_rd_waits_for_it_and_loses_no_pulse() -> None:
    cell = make_cell(QUICK)
    command(cell, "cmd_home")  # at once, as the HMI does: the program waits for RD
    run(cell, lambda c: flag(c, "st_servo_ready"), 2 * RD_DELAY_MS)
    assert flag(cell, "st_homing") and current_values(cell) == (0, 0, 0)  # taken, not started
    run(cell, homed, 30_000)
    assert homed(cell) and positions(cell) == (0, 0, 0, 0)
    move(cell, (100_000, -40_000, 30_000, 24_000), (50_000, 20_000, 15_000, 12_000), max_s=10.0)
    assert positions(cell) == (100_000, -40_000, 30_000, 24_000)
    assert lost(cell) == {a: 0 for a in AXES}
