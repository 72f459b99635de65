"""Commands the program refuses say so: a refusal bit in D30, never a silently dropped command;
and a refusal is information, not a fault: it does not stop what is running.

Refusal bits (the register contract): 5 not homed, 9 busy, 10 an axis with frequency 0 is not
at its target, 11 a target or frequency outside the accepted range, 15 another controller holds
the lease. The ranges are those of the FX3U's DDRVA and the FX2N-1PG
(docs/hardware.md#positioning-instructions: ±999,999 pulses, 10-100,000 Hz).
"""

from __future__ import annotations

import pytest

from emulator.cell import Cell
from emulator.plc.positioning.devices import MAX_FREQ_HZ, MAX_TARGET_PLS, MIN_FREQ_HZ
from emulator.pulse_unit.bfm import MAX_ADDRESS_PLS, MAX_SPEED_HZ, MIN_SPEED_HZ
from protocols import contract
from tests.helpers.cell import (
    alarm_code,
    command,
    current_values,
    encoders,
    flag,
    homed_cell,
    move_finished,
    positions,
    reset,
    run,
    set_move,
)
from tests.helpers.plc import plc_home, plc_move

BIT_NOT_HOMED = 1 << 5
BIT_BUSY = 1 << 9
BIT_FREQ_0 = 1 << 10
BIT_RANGE = 1 << 11
LONG_X = (200_000, 0, 0, 0)  # 400 mm at 500 pls/mm, 2 s at 100 kHz
LONG_X_HZ = (100_000, 0, 0, 0)


def _start_long_move(cell: Cell) -> None:
    set_move(cell, LONG_X, LONG_X_HZ)
    cell.step(5)
    assert flag(cell, "st_moving")


def test_the_contract_ranges_are_the_hardware_ranges() -> None:
    assert contract.TARGET_LIMIT_PLS == MAX_TARGET_PLS == MAX_ADDRESS_PLS == 999_999
    assert (contract.FREQ_MIN_HZ, contract.FREQ_MAX_HZ) == (MIN_FREQ_HZ, MAX_FREQ_HZ)
    assert (contract.FREQ_MIN_HZ, contract.FREQ_MAX_HZ) == (MIN_SPEED_HZ, MAX_SPEED_HZ)
    assert (contract.FREQ_MIN_HZ, contract.FREQ_MAX_HZ) == (10, 100_000)


def test_refusal_bits_do_not_stop_motion_and_every_other_bit_does() -> None:
    refusals = {b for b, text in contract.ALARM_BITS.items() if "refused" in text}
    assert refusals == {5, 9, 10, 11, 15}
    assert set(contract.STOPS_MOTION) == set(contract.ALARM_BITS) - refusals
    assert contract.STOPS_MOTION_MASK == 0b0111_0001_1101_1111  # bits 0-4, 6-8 and 12-14


def test_a_second_move_while_moving_is_refused_with_bit_9_and_the_move_goes_on() -> None:
    cell = homed_cell()
    _start_long_move(cell)
    command(cell, "cmd_move")  # the double click
    cell.step(2)
    assert not flag(cell, "cmd_move"), "the command bit is taken (cleared) even when refused"
    assert alarm_code(cell) == BIT_BUSY and flag(cell, "st_alarm")
    assert flag(cell, "st_moving")
    run(cell, move_finished, 3_000)
    assert move_finished(cell) and positions(cell) == LONG_X
    assert alarm_code(cell) == BIT_BUSY, "the refusal stays visible until the next command"
    plc_move(cell, (100_000, 0, 0, 0), (50_000, 0, 0, 0))  # accepted: clears it
    assert alarm_code(cell) == 0 and not flag(cell, "st_alarm")


def test_a_refusal_stays_until_a_reset() -> None:
    cell = homed_cell()
    _start_long_move(cell)
    command(cell, "cmd_move")
    run(cell, move_finished, 3_000)
    assert alarm_code(cell) == BIT_BUSY
    reset(cell)
    assert alarm_code(cell) == 0 and flag(cell, "st_homed")


def test_home_while_moving_is_refused_with_bit_9_and_the_move_goes_on() -> None:
    cell = homed_cell()
    _start_long_move(cell)
    command(cell, "cmd_home")
    cell.step(2)
    assert alarm_code(cell) == BIT_BUSY
    assert not flag(cell, "st_homing") and flag(cell, "st_moving")
    run(cell, move_finished, 3_000)
    assert positions(cell) == LONG_X
    plc_home(cell)  # bit 9 does not block homing, and homing clears it
    assert alarm_code(cell) == 0
    assert flag(cell, "st_homed")


def test_a_move_while_homing_is_refused_and_homing_goes_on() -> None:
    cell = homed_cell()
    command(cell, "cmd_home")
    cell.step(5)
    assert flag(cell, "st_homing")
    command(cell, "cmd_move")
    cell.step(2)
    assert alarm_code(cell) == BIT_NOT_HOMED | BIT_BUSY
    assert flag(cell, "st_homing")
    run(cell, lambda c: flag(c, "st_homed"), 30_000)  # the refusal does not stop homing
    assert flag(cell, "st_homed")
    assert positions(cell) == (0, 0, 0, 0)


def _refused(cell: Cell, target: tuple[int, ...], freqs_hz: tuple[int, ...], bit: int) -> None:
    """cmd_move with these values is taken, refused with `bit`, and nothing moves."""
    cell.step(500)  # let the last move's droop settle
    before_pls, before_enc = positions(cell), encoders(cell)
    set_move(cell, target, freqs_hz)
    cell.step(300)
    assert not flag(cell, "cmd_move")
    assert alarm_code(cell) == bit
    assert not flag(cell, "st_moving") and not flag(cell, "st_move_done")
    assert positions(cell) == before_pls
    for now, was in zip(encoders(cell), before_enc, strict=True):
        assert abs(now - was) < 0.5


def test_a_frequency_0_axis_that_is_not_at_its_target_refuses_the_whole_move() -> None:
    cell = homed_cell()
    plc_move(cell, (1_000, 0, 0, 0), (10_000, 0, 0, 0))
    _refused(cell, (5_000, 2_000, 0, 0), (20_000, 0, 0, 0), BIT_FREQ_0)  # y asked, 0 Hz
    _refused(cell, (1_000, 0, 0, 300), (0, 0, 0, 0), BIT_FREQ_0)  # w asked, 0 Hz


def test_a_frequency_0_axis_at_its_target_stays_and_the_move_is_done() -> None:
    cell = homed_cell()
    plc_move(cell, (1_000, 0, -500, 0), (10_000, 0, 5_000, 0))
    plc_move(cell, (3_000, 0, -500, 0), (10_000, 0, 0, 0))
    assert positions(cell) == (3_000, 0, -500, 0) and alarm_code(cell) == 0


@pytest.mark.parametrize(
    ("axis", "target", "freq_hz"),
    [
        (0, contract.TARGET_LIMIT_PLS + 1, 50_000),
        (1, -contract.TARGET_LIMIT_PLS - 1, 50_000),
        (3, contract.TARGET_LIMIT_PLS + 1, 50_000),
        (0, 1_000, contract.FREQ_MIN_HZ - 1),
        (2, 1_000, contract.FREQ_MAX_HZ + 1),
        (3, 1_000, contract.FREQ_MAX_HZ + 1),
        (0, 1_000, -50_000),
    ],
)
def test_a_value_outside_the_accepted_range_refuses_the_move(
    axis: int, target: int, freq_hz: int
) -> None:
    cell = homed_cell()
    t, f = [0, 0, 0, 0], [0, 0, 0, 0]
    t[axis], f[axis] = target, freq_hz
    t[(axis + 1) % 4], f[(axis + 1) % 4] = 500, 10_000  # a valid axis does not move either
    _refused(cell, tuple(t), tuple(f), BIT_RANGE)


@pytest.mark.parametrize("freq_hz", [contract.FREQ_MIN_HZ, contract.FREQ_MAX_HZ])
def test_the_range_limits_themselves_are_accepted(freq_hz: int) -> None:
    cell = homed_cell()
    target = (contract.TARGET_LIMIT_PLS, 0, 0, -contract.TARGET_LIMIT_PLS)
    set_move(cell, target, (freq_hz, 0, 0, freq_hz))
    cell.step(20)
    assert alarm_code(cell) == 0 and flag(cell, "st_moving")
    before = current_values(cell)[0]
    cell.step(300)  # at 10 Hz: 3 pulses at most, at least one
    assert current_values(cell)[0] > before  # x runs toward +999,999
    assert cell.pg.current_address() < 0  # w toward -999,999
