"""Absolute moves at cell level, after homing: exact pulse counts, arrival, DDRVA direction,
and the linkage (eqs. 17-18) of four axes arriving together.

Expected values: the target itself (absolute positioning: the current value must equal it
exactly), PA10 = 100 (INP), the trapezoid of docs/hardware.md#fx3u-positioning (slope = max /
D8348; the program sets
max := the commanded speed, so every axis ramps up in D8348 = 100 ms and a move of N pulses at
f takes N/f + 100 ms), and the linkage frequencies from hmi.linkage.link.
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from emulator.cell import Cell
from hmi.linkage import link
from tests.helpers.cell import (
    ACCEL_MS,
    AXES,
    PA10_PLS,
    SCAN_NS,
    current_values,
    encoders,
    flag,
    homed_cell,
    link_freqs,
    move,
    move_finished,
    positions,
    set_move,
)

HOMING_OFFSET_PLS = 2.1  # where homing left each joint (test_cell_homing: ≤ 2 creep pulses)
M_DIRECTION_X = 100  # DDRVA D100 D200 Y000 M100 (paper section 3)
Y_SIGN_X = 0o10  # Y010, x drive NP (sign)
M_BUSY = {"x": 8340, "z": 8350, "y": 8360}  # M8340 (Y000), M8350 (Y001), M8360 (Y002)


def cumulative_command(cell: Cell) -> list[int]:
    return [cell.drives[a].monitor().cumulative_command_pls for a in AXES]


TARGET = (123_457, -45_679, 23_456, 31_001)
FREQS = (50_000, 18_502, 9_501, 12_557)


@dataclass
class Moved:
    cell: Cell
    command_deltas: list[int]  # each drive's cumulative command pulses over the move
    enc_at_done: tuple[float, ...]
    inp_at_done: bool


@pytest.fixture(scope="module")
def moved() -> Moved:
    """One homed cell after one linked move of all four axes to TARGET."""
    cell = homed_cell()
    start = positions(cell)
    assert start == (0, 0, 0, 0)
    cum0 = cumulative_command(cell)
    move(cell, TARGET, FREQS, max_s=5.0)
    at_done = encoders(cell)
    inp_at_done = flag(cell, "st_in_position")
    deltas = [c - c0 for c, c0 in zip(cumulative_command(cell), cum0, strict=True)]
    return Moved(cell, deltas, at_done, inp_at_done)


def test_current_values_equal_the_target_exactly(moved: Moved) -> None:
    cell = moved.cell
    assert positions(cell) == TARGET  # D110-D117
    x, y, z, w = TARGET
    assert current_values(cell) == (x, y, z)  # D8340, D8360, D8350
    assert cell.pg.current_address() == w


def test_each_drive_saw_exactly_the_commanded_pulses(moved: Moved) -> None:
    # MR-J4-A cumulative command pulses (monitor, command sense): exactly Δ, signed
    assert moved.command_deltas == list(TARGET)


def test_encoders_within_pa10_at_move_done(moved: Moved) -> None:
    assert moved.inp_at_done  # st_in_position: all four INP
    for axis, enc, target in zip(AXES, moved.enc_at_done, TARGET, strict=True):
        assert abs(enc - target) <= PA10_PLS + HOMING_OFFSET_PLS, axis


def test_encoders_within_two_pulses_after_settling(moved: Moved) -> None:
    cell = moved.cell
    cell.step(500)
    for axis, enc, target in zip(AXES, encoders(cell), TARGET, strict=True):
        assert abs(enc - target) <= HOMING_OFFSET_PLS, axis


def test_a_second_absolute_move_returns_exactly() -> None:
    cell = homed_cell()  # its own cell: the module's `moved` stays where it arrived
    move(cell, TARGET, FREQS, max_s=5.0)
    back = (1_000, 2_000, -3_000, -4_000)
    lm = link(positions(cell), back)
    move(cell, back, link_freqs(lm), max_s=5.0)
    assert positions(cell) == back
    cell.step(500)
    for axis, enc, target in zip(AXES, encoders(cell), back, strict=True):
        assert abs(enc - target) <= HOMING_OFFSET_PLS, axis


# ---- DDRVA direction (the paper's example: 100 → 225 and 375 → 225) ---------------------
@pytest.mark.parametrize(("first", "forward"), [(100, True), (375, False)])
def test_ddrva_picks_the_direction_itself(first: int, forward: bool) -> None:
    cell = homed_cell()
    move(cell, (first, 0, 0, 0), (1_000, 0, 0, 0), max_s=2.0)
    enc_before = cell.encoder_in_command_pulses("x")
    set_move(cell, (225, 0, 0, 0), (1_000, 0, 0, 0))
    seen: set[tuple[bool, bool]] = set()
    mem = cell.memory
    for _ in range(2_000):
        cell.step(1)
        if flag(cell, "st_moving"):
            seen.add((bool(mem.m[M_DIRECTION_X]), bool(mem.y[Y_SIGN_X])))
        if move_finished(cell):
            break
    assert move_finished(cell)
    assert seen == {(forward, forward)}  # M100 set by DDRVA, copied to Y010 every moving scan
    assert bool(mem.m[M_DIRECTION_X]) is forward  # the direction flag keeps its last value
    assert not mem.y[Y_SIGN_X]  # the sign output drops with the move
    assert positions(cell)[0] == 225
    cell.step(300)
    enc = cell.encoder_in_command_pulses("x")
    assert abs(enc - 225) <= HOMING_OFFSET_PLS
    assert (enc > enc_before) is forward


# ---- linkage: four axes arrive within one scan of each other ----------------------------
def test_four_axes_arrive_within_one_scan() -> None:
    cell = homed_cell()
    target = (150_000, -90_000, 60_000, 55_000)
    lm = link(positions(cell), target)
    freqs = link_freqs(lm)
    assert all(freqs)  # all four move
    set_move(cell, target, freqs)
    busy_scans: dict[str, list[int]] = {a: [] for a in AXES}
    mem = cell.memory
    for scan in range(5_000):
        cell.step(1)
        for a, m in M_BUSY.items():
            if mem.m[m]:
                busy_scans[a].append(scan)
        if not cell.pg.read_bfm(28) & 1:  # BFM#28 b0: READY(1) / BUSY(0)
            busy_scans["w"].append(scan)
        if move_finished(cell):
            break
    assert move_finished(cell) and positions(cell) == target
    starts = {a: s[0] for a, s in busy_scans.items()}
    ends = {a: s[-1] for a, s in busy_scans.items()}
    assert max(starts.values()) - min(starts.values()) <= 1
    assert max(ends.values()) - min(ends.values()) <= 1
    # each axis busy for its trapezoid: N/f + the 100 ms ramp (eq. 17's t = 1.5 s here)
    expected_scans = (lm.duration_s + ACCEL_MS / 1000) * 1e9 / SCAN_NS
    for a in AXES:
        assert abs(len(busy_scans[a]) - expected_scans) <= 2, a
