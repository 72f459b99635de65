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


def wait_for_rd(d: MRJ4A) -> int:
    """Advance 1 ms intervals with idle lines until RD is on; returns how many it took."""
    for k in range(1000):
        if d.rd:
            return k
        d.advance(MS, LineSignal(), LineSignal())
    raise AssertionError("no RD within 1 s of SON")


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


# ---- electronic gear: PA21 selects PA05 (initial) or PA06/PA07 ----------------------------
def test_a_bare_drive_is_a_factory_default_drive() -> None:
    d = MRJ4A()
    p = d.params
    assert (p.pa05, p.pa21, p.pa06, p.pa07, p.pa13) == (10000, 0x1001, 1, 1, 0x0100)
    # PA13 0100h: forward/reverse trains, PP forward. PA21 selects PA05 = 10000, so 10,000
    # pulses are one motor revolution: 10,000 × 4,194,304 / 10,000 = N encoder pulses.
    d.set_inputs(son=True)
    wait_for_rd(d)
    for _ in range(100):
        d.advance(MS, LineSignal(100, False), LineSignal())
    assert d.command_position_enc == N


def test_pa21_digit_4_zero_selects_the_gear_pa06_pa07() -> None:
    d = MRJ4A(DriveParams(pa13=0x0001, pa21=0x0001))  # PA06/PA07 = 1/1, PA05 = 10000 unused
    d.set_inputs(son=True)
    wait_for_rd(d)
    run(d, 100, 100)
    assert d.command_position_enc == 10_000  # one encoder pulse per command pulse


def test_pa05_through_pa21_equals_the_same_gear_through_pa06_pa07() -> None:
    # 4,194,304 / 10,000 = 262,144 / 625: the same ratio, so the same motion, bit for bit.
    a = MRJ4A(DriveParams(pa13=0x0001, pa05=10000))
    b = MRJ4A(DriveParams(pa13=0x0001, pa21=0x0001, pa06=262_144, pa07=625))
    for d in (a, b):
        d.set_inputs(son=True)
        wait_for_rd(d)
        run(d, 37, 73)
        run(d, 50)
    core_a, core_b = a.snapshot()["core"], b.snapshot()["core"]
    assert core_a.pop("cmd_num") * 625 == core_b.pop("cmd_num") * 10_000  # pulses × CMX
    assert core_a == core_b
    assert a.command_position_enc == 2701 * N // 10_000  # 37 × 73 = 2701 pulses, floored


@pytest.mark.parametrize("value", [1000, 1_000_000])
def test_pa05_range_ends_are_accepted(value: int) -> None:
    assert DriveParams(pa05=value).gear() == (N, value)


@pytest.mark.parametrize(
    ("name", "value", "needle"),
    [
        ("PA05", 0, r"PA05=0: allowed range 1000..1000000"),  # the MR-J3's "use the gear"
        ("PA05", 999, r"PA05=999: allowed range 1000..1000000"),
        ("PA05", 1_000_001, r"PA05=1000001: allowed range 1000..1000000"),
        ("PA21", 0x0002, r"PA21=0x0002: digit 1 \(one-touch tuning\) 0-1"),
        ("PA21", 0x1010, r"PA21=0x1010: .*digits 2-3 0"),
        ("PA21", 0x2001, r"PA21=0x2001: .*digit 4 \(electronic gear selection"),
    ],
)
def test_gear_parameters_out_of_range_are_refused(name: str, value: int, needle: str) -> None:
    d = MRJ4A(name="x")
    before = d.params
    with pytest.raises(ParameterError, match=needle):
        d.set_parameter(name, value)
    assert d.params == before


def test_the_gear_ratio_is_checked_when_pa21_selects_the_gear() -> None:
    d = MRJ4A()
    d.set_parameter("PA06", 9000)  # CMX/CDV = 9000 > 8484, but PA05 is in use: accepted
    with pytest.raises(ParameterError, match=r"PA06/PA07=9000/1: CMX/CDV must lie in"):
        d.set_parameter("PA21", 0x0001)
    assert d.params.pa21 == 0x1001 and d.params.gear() == (N, 10000)
