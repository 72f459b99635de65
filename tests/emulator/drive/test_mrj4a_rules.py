"""MR-J4-A rules from the audit of issue 12 (docs/hardware.md#mr-j4-a): the error-excessive
level PC43, the electronic gear selection PA21/PA05 of a factory-default drive, and RD after SON.

Expected values are worked out by hand in the comments (4,194,304 encoder pulses per motor
revolution; a blocked shaft's droop grows by exactly the command).
"""

from __future__ import annotations

import pytest

from cellspec.errors import ParameterError
from emulator.drive.mrj4a import MRJ4A, DriveParams
from emulator.signals import LineSignal

N = 4_194_304  # encoder pulses per revolution
MS = 1_000_000  # ns
FWD = LineSignal(0, True)  # sign line ON = forward (pulse + sign, positive logic)


def run(d: MRJ4A, ms: int, pulses: int = 0) -> None:
    for _ in range(ms):
        d.advance(MS, LineSignal(pulses, False), FWD)


# ---- PC43: error excessive alarm level ------------------------------------------------------
def test_pc43_is_the_error_excessive_level() -> None:
    # PA05 = 10000: 100 pulses/ms on a blocked shaft = 0.01 rev of droop per ms, so PC43 = 2
    # is reached exactly after 200 ms (not beyond: no alarm) and passed in the next interval.
    d = MRJ4A(DriveParams(pa13=0x0001, pa05=10000, pc43=2))
    d.set_inputs(son=True)
    d.set_blocked(True)
    run(d, 200, 100)
    assert d.alarm is None and d.droop_enc == 2 * N
    run(d, 1, 100)
    assert d.alarm == 0x52


def test_the_default_error_excessive_level_is_three_revolutions() -> None:
    assert DriveParams().pc43 == 3


def test_pc24_is_refused_with_the_name_of_pc43() -> None:
    d = MRJ4A(name="x")
    before = d.params
    with pytest.raises(ParameterError, match=r"^drive x: PC24: use PC43: .*function-selection"):
        d.set_parameter("PC24", 5)
    assert d.params == before
    with pytest.raises(ParameterError, match=r"PC43=0: allowed range 1..1000"):
        d.set_parameter("PC43", 0)
