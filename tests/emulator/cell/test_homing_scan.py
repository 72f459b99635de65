"""The home position does not depend on the scan period: DSZR's zero-phase input (X000-X007)
and the FX2N-1PG's PG0 are interrupt inputs, so the pulses stop at the Z phase inside the
scan, and the clear signal drops the droop there (docs/hardware.md#positioning-instructions).

Before this rule the home offset from the Z phase grew with the scan (x: -0.9 / -1.1 / -8.9 /
-12.7 command pulses at 0.5 / 1 / 5 / 10 ms; `python benchmarks/homing_offset.py`). Each cell
homes from QUICK; every joint must then stand on its Z phase (joint 0) to the command pulse,
the same at every scan period.
"""

from __future__ import annotations

import functools

import pytest

from emulator.cell import Cell
from tests.helpers.cell import AXES, QUICK, command, current_values, homed, make_cell, run

SCANS_US = (500, 1000, 5000, 10_000)


@functools.cache
def homed_at(scan_us: int) -> Cell:
    cell = make_cell(QUICK, f"[plc]\nscan_period_us = {scan_us}\n")
    command(cell, "cmd_home")
    run(cell, homed, 40_000_000 // scan_us)
    assert homed(cell), f"not homed at a {scan_us} us scan"
    cell.run_until(time_ns=cell.now_ns + 200_000_000)  # the loops settle
    return cell


@pytest.mark.parametrize("axis", AXES)
def test_the_home_position_is_the_same_at_every_scan_period_to_the_pulse(axis: str) -> None:
    homes = {scan: homed_at(scan).encoder_in_command_pulses(axis) for scan in SCANS_US}
    assert {round(h) for h in homes.values()} == {0}, homes
    assert max(homes.values()) - min(homes.values()) < 0.5, homes


@pytest.mark.parametrize("scan_us", SCANS_US)
def test_every_current_value_is_zero_after_homing_at_any_scan(scan_us: int) -> None:
    cell = homed_at(scan_us)
    assert current_values(cell) == (0, 0, 0)
    assert cell.pg.current_address() == 0
