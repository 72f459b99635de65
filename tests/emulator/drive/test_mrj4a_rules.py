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
from tests.helpers.drive import servo_on, wait_rd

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
    d = servo_on(MRJ4A(DriveParams(pa13=0x0001, pa05=10000, pc43=2)))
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
    wait_rd(d)
    for _ in range(100):
        d.advance(MS, LineSignal(100, False), LineSignal())
    assert d.command_position_enc == N


def test_pa21_digit_4_zero_selects_the_gear_pa06_pa07() -> None:
    d = MRJ4A(DriveParams(pa13=0x0001, pa21=0x0001))  # PA06/PA07 = 1/1, PA05 = 10000 unused
    d.set_inputs(son=True)
    wait_rd(d)
    run(d, 100, 100)
    assert d.command_position_enc == 10_000  # one encoder pulse per command pulse


def test_pa05_through_pa21_equals_the_same_gear_through_pa06_pa07() -> None:
    # 4,194,304 / 10,000 = 262,144 / 625: the same ratio, so the same motion, bit for bit.
    a = MRJ4A(DriveParams(pa13=0x0001, pa05=10000))
    b = MRJ4A(DriveParams(pa13=0x0001, pa21=0x0001, pa06=262_144, pa07=625))
    for d in (a, b):
        d.set_inputs(son=True)
        wait_rd(d)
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


# ---- RD after SON; pulses before RD are lost ------------------------------------------------
# The chosen delay (docs/hardware.md#mr-j4-a RD, R): about 95 ms to base circuit on and 5 ms more
# to RD, modelled as one step 100 ms after SON, at the end of the interval that reaches it.
RD_MS = 100


def test_rd_comes_100_ms_after_son_and_the_pulses_before_it_are_lost() -> None:
    d = MRJ4A(DriveParams(pa13=0x0001, pa05=10000), name="x")
    d.set_inputs(son=True)
    for _ in range(RD_MS - 1):
        run(d, 1, 50)
        assert not d.rd and not d.inp
    run(d, 1, 50)  # the 100th interval: RD at its end; its 50 pulses are lost too
    assert d.rd
    assert d.lost_command_pls == RD_MS * 50  # 5,000 pulses, none followed:
    assert d.position_enc == 0 and d.command_position_enc == 0 and d.droop_enc == 0
    assert d.monitor().cumulative_command_pls == 0
    run(d, 1, 50)  # after RD the pulses are followed: 50 × 419.4304 = 20,971.52 → 20,971 enc
    assert d.command_position_enc == 20_971 and d.lost_command_pls == 5_000
    assert d.snapshot()["core"]["lost_command_pls"] == 5_000


def test_rd_waits_for_the_interval_that_reaches_the_delay() -> None:
    # 0.3 ms intervals: 333 of them are 99.9 ms, the 334th ends at 100.2 ms.
    d = MRJ4A(DriveParams(pa13=0x0001))
    d.set_inputs(son=True)
    for _ in range(333):
        d.advance(300_000, LineSignal(), FWD)
    assert not d.rd
    d.advance(300_000, LineSignal(), FWD)
    assert d.rd


def test_son_off_during_the_wait_starts_it_again() -> None:
    d = MRJ4A(DriveParams(pa13=0x0001))
    d.set_inputs(son=True)
    run(d, 60)
    d.set_inputs(son=False)
    run(d, 1)
    d.set_inputs(son=True)
    assert wait_rd(d) == RD_MS  # the full delay from the second SON, not 40 ms


@pytest.mark.parametrize("cause", ["servo off", "alarm", "forced stop"])
def test_pulses_with_rd_off_are_lost_and_counted(cause: str) -> None:
    d = servo_on(MRJ4A(DriveParams(pa13=0x0001, pa05=10000)))
    if cause == "servo off":
        d.set_inputs(son=False)
    elif cause == "alarm":
        d.raise_alarm(0x52)
    else:
        d.set_inputs(son=True, em2=False)
    run(d, 10, 30)  # 300 pulses with RD off
    assert not d.rd and d.lost_command_pls == 300 and d.command_position_enc == 0
    d.power_off()
    run(d, 10, 30)  # unpowered: the input counts nothing, not even as lost
    assert d.lost_command_pls == 300


def test_the_lost_count_survives_snapshot_and_restore() -> None:
    d = MRJ4A(DriveParams(pa13=0x0001))
    d.set_inputs(son=True)
    run(d, 40, 7)  # 280 pulses lost, 60 ms of the wait left
    fresh = MRJ4A()
    fresh.restore(d.snapshot())
    assert fresh.lost_command_pls == 280 and not fresh.rd
    assert wait_rd(fresh) == RD_MS - 40
