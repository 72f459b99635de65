"""Lost pulses on a line (emulator/cell/faults.py): the count drops, everything else the line
says (its level, and a zero stop's "end at the Z phase") passes through."""

from __future__ import annotations

from emulator.cell.faults import LineFaults
from emulator.signals import ZERO_STOP, LineSignal


def test_lost_pulses_keep_the_lines_level_and_zero_stop() -> None:
    faults = LineFaults()
    faults.lose("x", 3)
    pp, np = faults.take("x", LineSignal(5, False, ZERO_STOP), LineSignal(0, True))
    assert pp == LineSignal(2, False, ZERO_STOP) and np == LineSignal(0, True)
    assert faults.lost_pls["x"] == 3 and "x" not in faults.pending_pls


def test_the_wrist_loses_on_fp_then_rp() -> None:
    faults = LineFaults()
    faults.lose("w", 4)
    fp, rp = faults.take("w", LineSignal(3), LineSignal(2, True))
    assert (fp.pulses, rp.pulses, rp.level) == (0, 1, True) and faults.lost_pls["w"] == 4
