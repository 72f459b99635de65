"""A homing sent in the very scan a move reports done homes every axis.

A move's finished DDRVA keeps its output (docs/hardware.md#positioning-instructions, output
occupancy) until its rung runs with the drive contact OFF, which in palletizer.il is later in
the scan than the homing rungs: a DSZR started in that scan would have its rising edge refused
and the axis would never home (the watchdog, bit 12, then stops the homing). The program waits
for Y000-Y002 to be free (M8348/M8358/M8368 OFF) before it starts the homing phases."""

from __future__ import annotations

from tests.helpers.cell import alarm_code, command, flag, homed, homed_cell, positions, run
from tests.helpers.plc import plc_move

SCANS_PER_S = 1000


def test_a_homing_sent_as_a_move_finishes_homes_every_axis() -> None:
    cell = homed_cell()
    plc_move(cell, (50_000, 30_000, -20_000, 5_000), (100_000, 60_000, 40_000, 10_000))
    assert flag(cell, "st_move_done")  # the scan the move reported done
    command(cell, "cmd_home")
    run(cell, lambda c: homed(c) or bool(alarm_code(c)), 60 * SCANS_PER_S)
    assert alarm_code(cell) == 0 and homed(cell) and positions(cell) == (0, 0, 0, 0)
