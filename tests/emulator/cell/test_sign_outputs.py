"""The sign outputs Y010-Y012 against the pulses they qualify, in lockstep on the cell.

The drive takes the sign with every pulse (pulse train + sign, NP ON = forward). Pulses start
when the instruction executes, mid-scan, while the Y outputs refresh at END: the first
interval of a start carries the sign the last END left (docs/positioning.md "When pulses
start", docs/hardware.md#positioning-instructions). So a sign is right only if it is settled a
scan before the first pulse, and it must hold while a stopped output still decelerates.
"""

from __future__ import annotations

import pytest

from emulator.cell import Cell
from tests.helpers.cell import (
    PA10_PLS,
    QUICK,
    alarm_code,
    command,
    current_values,
    encoders,
    homed,
    homed_cell,
    make_cell,
    move,
    move_finished,
    run,
    set_move,
)

# axis -> (index in current_values/encoders, its sign output, its busy flag M8340/M8350/M8360)
AXIS = {"x": (0, 0o10, 8340), "y": (1, 0o12, 8360), "z": (2, 0o11, 8350)}
CHANNEL = {"x": 0, "y": 2, "z": 1}  # Y000, Y002, Y001
FAR = {"x": 200_000, "y": 40_000, "z": 40_000}  # targets a cruise away, well inside the travel
FREQ = {"x": 50_000, "y": 20_000, "z": 20_000}


def _stopped_mid_move(cell: Cell, axis: str, target: int) -> None:
    i = AXIS[axis][0]
    targets, freqs = [0, 0, 0, 0], [0, 0, 0, 0]
    targets[i], freqs[i] = target, FREQ[axis]
    set_move(cell, tuple(targets), tuple(freqs))
    cell.step(400)  # cruising
    command(cell, "cmd_stop")
    run(cell, lambda c: not c.memory.m[AXIS[axis][2]], 1_000)  # until the output stops
    cell.step(200)  # the drive settles


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_a_stop_mid_move_leaves_the_current_value_on_the_encoder(axis: str) -> None:
    i = AXIS[axis][0]
    cell = homed_cell()
    _stopped_mid_move(cell, axis, FAR[axis])
    forward_cv = current_values(cell)[i]
    assert 0 < forward_cv < FAR[axis]  # stopped short, after a decelerating stop
    assert abs(encoders(cell)[i] - forward_cv) <= PA10_PLS
    # and back the other way from there (the sign OFF), stopped again
    _stopped_mid_move(cell, axis, -FAR[axis])
    back_cv = current_values(cell)[i]
    assert -FAR[axis] < back_cv < forward_cv
    assert abs(encoders(cell)[i] - back_cv) <= PA10_PLS


def _recorded(cell: Cell, scans: int, done: object = None) -> list[tuple[tuple[int, ...], ...]]:
    """Per scan: (current values x, y, z), (sign outputs x, y, z) after the scan."""
    rows = []
    for _ in range(scans):
        cell.step(1)
        y = cell.memory.y
        rows.append((current_values(cell), tuple(y[AXIS[a][1]] for a in ("x", "y", "z"))))
        if callable(done) and done(cell):
            break
    return rows


def _sign_faults(rows: list[tuple[tuple[int, ...], ...]]) -> list[tuple[int, str]]:
    """(scan, axis) of every interval whose pulses went out beside a sign that was not
    already their direction at the END before (a current value of 0 after the interval is a
    DSZR clear, not pulses: skipped)."""
    faults = []
    for k in range(1, len(rows)):
        for j, a in enumerate(("x", "y", "z")):
            before, after = rows[k - 1][0][j], rows[k][0][j]
            if after == before or after == 0:
                continue
            forward = after > before
            if rows[k - 1][1][j] != forward or rows[k][1][j] != forward:
                faults.append((k, a))
    return faults


def test_the_shipped_program_settles_every_sign_a_scan_before_its_pulses() -> None:
    cell = make_cell(QUICK)
    command(cell, "cmd_home")
    rows = _recorded(cell, 30_000, homed)
    assert homed(cell)
    for reg in (8342, 8352, 8362):  # a bias: starts put pulses in their first interval
        cell.memory.d[reg] = 5_000
    for target in ((150_000, 30_000, -20_000, 0), (1_000, -25_000, 35_000, 0)):
        set_move(cell, target, (50_000, 20_000, 20_000, 0))
        rows += _recorded(cell, 10_000, move_finished)
        assert move_finished(cell)
    set_move(cell, (100_000, 0, 0, 0), (50_000, 20_000, 20_000, 0))
    rows += _recorded(cell, 300)
    command(cell, "cmd_stop")
    rows += _recorded(cell, 500)
    moved = {a for j, a in enumerate("xyz") if len({r[0][j] for r in rows}) > 100}
    assert moved == {"x", "y", "z"}
    assert _sign_faults(rows) == []


# A program that copies DDRVI's direction flag to the sign in a later rung of the same scan:
# the hazard. SON on, a bias of 5 kHz (first ms: 5 pulses + 9.5e5 Hz/s · (1 ms)² / 2 = 5.475,
# so 5 pulses before the sign reaches the terminal), 1000 pulses forward on M0.
HAZARD = """
LD M8002
MOV K5000 D8342
LD M8000
OUT Y013
LD M0
DDRVI K1000 K10000 Y000 M100
LD M0
AND M100
OUT Y010
END
"""
# The same move with the sign set one scan ahead: the DDRVI waits for the sign's image.
SETTLED = HAZARD.replace("LD M0\nDDRVI", "LD M0\nAND Y010\nDDRVI").replace("AND M100\n", "")


@pytest.mark.parametrize(("program", "lost"), [(HAZARD, 2 * 5), (SETTLED, 0)])
def test_a_sign_copied_in_the_start_scan_misses_the_first_pulses(program: str, lost: int) -> None:
    cell = Cell(make_cell(QUICK).desc, program=program)
    cell.step(300)  # servo on, ready
    drive = cell.drives["x"]
    cum0 = drive.monitor().cumulative_command_pls
    cell.memory.m[0] = 1
    cell.step(300)
    assert cell.memory.get_s32("D", 8340) == 1000
    # the drive took the first interval's pulses as reverse: 1000 - 2 · 5
    assert drive.monitor().cumulative_command_pls - cum0 == 1000 - lost


def test_a_move_after_a_stop_waits_until_the_outputs_stand() -> None:
    # a move sent while an output still decelerates is refused (bit 9) instead of losing its
    # DDRVA edge on the busy output; once it stands, the same move runs
    cell = homed_cell()
    set_move(cell, (FAR["x"], 0, 0, 0), (FREQ["x"], 0, 0, 0))
    cell.step(400)
    command(cell, "cmd_stop")
    cell.step(3)
    assert cell.memory.m[8340]  # still decelerating
    set_move(cell, (0, 0, 0, 0), (FREQ["x"], 0, 0, 0))
    cell.step(3)
    assert alarm_code(cell) & (1 << 9)  # refused: an output still stops
    run(cell, lambda c: not c.memory.m[8340], 1_000)
    move(cell, (0, 0, 0, 0), (FREQ["x"], 0, 0, 0), max_s=10.0)
    assert current_values(cell)[0] == 0
