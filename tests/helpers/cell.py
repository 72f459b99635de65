"""Shared helpers for the cell-level tests (tests/emulator/test_cell_*.py), and the checks that
the helpers' starting positions really lie where their names say.

Every expected number here is derived by hand from the default cell description
(cellspec/data/cell.toml) and the switch-placement rule of docs/drive.md ("Switch placement"),
never read back from the code under test:

- x: 20 mm lead, PA05 = 10000 → x_div = 500 pls/mm; one pitch (motor revolution) = 20 mm.
  DOG +0.5..+0.9 pitch = +10..+18 mm (its rear end half a revolution before joint 0, where
  DSZR stops: the first Z phase past the rear end); limit switches 0.25 pitch outside the
  0..1000 mm travel:
  front ON below −5 mm, rear ON above 1005 mm; hard stops at −20 / 1020 mm.
- rotary axes: pitch = 360° / reducer ratio; pulses per degree = 10000 · ratio / 360.
  y (50:1): pitch 7.2°, DOG +3.6..+6.48°, limits ±86.8°, hard stops ±92.2°.
  z (80:1): pitch 4.5°, DOG +2.25..+4.05°, limits −61.125 / +46.125°, hard −64.5 / +49.5°.
  w (30:1): pitch 12°, limits ±153°, hard ±162°; the half-travel DOG (R, emulator/cell/config.py)
  runs from the − hard stop (−162°) to +0.4 pitch (+4.8°).
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Callable
from importlib import resources
from typing import Any

from cellspec.loader import loads_cell
from emulator.cell import Cell
from hmi.linkage import LinkedMove
from protocols import contract

DEFAULT_TEXT = resources.files("cellspec").joinpath("data", "cell.toml").read_text("utf-8")

AXES = ("x", "y", "z", "w")
SCAN_NS = 1_000_000  # [plc] scan_period_us default 1000
X_DIV_PLS_PER_MM = 500  # 10000 pls/rev / 20 mm lead
PULSES_PER_REV = 10_000  # PA05 of every drive in the default cell
RATIO = {"y": 50.0, "z": 80.0, "w": 30.0}
PA10_PLS = 100  # MR-J4-A in-position range default (docs/hardware.md#mr-j4-a)
PC43_REV = 3  # MR-J4-A error-excessive level default, revolutions (docs/hardware.md#mr-j4-a)
RD_DELAY_MS = 100  # MR-J4-A: RD this long after SON (docs/hardware.md#mr-j4-a RD, R)
ACCEL_MS = 100  # D8348 / D8358 / D8368 and 1PG BFM#15, set by the program's first scan
DPLSY_HZ = 50_000  # D0 in palletizer.il: the run to the x rear limit
ZERO_RETURN_HZ = 50_000  # D8346 / 1PG BFM#9
CREEP_HZ = 1_000  # D8345 / 1PG BFM#11
CLEAR_PULSE_MS = 20  # DSZR clear signal and 1PG CLR pulse width (R)
GRIPPER_CLOSE_MS = 150  # R

# Switch positions in joint units (see the module docstring).
X_REAR_LIMIT_MM = 1005.0
X_DOG_FAR_MM = 18.0
X_DOG_NEAR_MM = 10.0
# Each axis's DOG (joint units): (rear end, front end) for a return toward decreasing values.
DOG = {"x": (10.0, 18.0), "y": (3.6, 6.48), "z": (2.25, 4.05), "w": (-162.0, 4.8)}

# Where the axes stand at power-on, per starting case (x mm, y/z/w degrees). "front": DOG OFF
# on the side away from the origin-side limit (the approach side); "on_dog": on the DOG;
# "beyond": between the DOG and the origin-side limit (for w, whose DOG covers its whole - side,
# near the - limit); "far": past the far limit switch.
START = {
    "front": {"x": 420.0, "y": 12.0, "z": 8.0, "w": 30.0},
    "on_dog": {"x": 14.0, "y": 5.0, "z": 3.0, "w": -7.0},
    "beyond": {"x": -3.5, "y": -30.0, "z": -20.0, "w": -152.4},
    "far": {"x": 1010.0, "y": 88.0, "z": 47.5, "w": 155.0},
}
# A start that homes quickly (x just in front of its rear limit, the rest just past the DOG):
# the base of every test that only needs a homed cell.
QUICK = {"x": 1000.0, "y": 10.0, "z": 6.5, "w": 6.0}
START_KEYS = {"x": "x_mm", "y": "y_deg", "z": "z_deg", "w": "w_deg"}


def cell_text(start: dict[str, float] | None = None, extra: str = "") -> str:
    """The default cell description with a [start] table (and `extra` TOML) appended."""
    text = DEFAULT_TEXT
    if start is not None:
        text += "\n[start]\n" + "".join(f"{START_KEYS[a]} = {v!r}\n" for a, v in start.items())
    return text + ("\n" + extra if extra else "")


def make_cell(start: dict[str, float] | None = None, extra: str = "") -> Cell:
    return Cell(loads_cell(cell_text(start, extra), file="<test cell>"))


# ---- the register contract, read and written between scans (as the Modbus face does) ----
def idx(name: str) -> int:
    return contract.BY_NAME[name].ref.index


def flag(cell: Cell, name: str) -> bool:
    return bool(cell.memory.m[idx(name)])


def command(cell: Cell, name: str) -> None:
    cell.memory.m[idx(name)] = 1


def alarm_code(cell: Cell) -> int:
    return int(cell.memory.d[idx("alarm_code")])


Pulses4 = tuple[int, int, int, int]


def positions(cell: Cell) -> Pulses4:
    """D110-D117: the current values the program publishes (x, y, z, w)."""
    first = idx("position_x")
    x, y, z, w = (cell.memory.get_s32("D", first + 2 * i) for i in range(4))
    return (x, y, z, w)


def link_freqs(move: LinkedMove) -> Pulses4:
    """The per-axis frequencies of a linked move (eqs. 17-18), 0 for an axis that stays."""
    x, y, z, w = (move.freq_hz(a) for a in AXES)
    return (x, y, z, w)


def current_values(cell: Cell) -> tuple[int, int, int]:
    """D8340 (Y000 = x), D8360 (Y002 = y), D8350 (Y001 = z)."""
    mem = cell.memory
    return (mem.get_s32("D", 8340), mem.get_s32("D", 8360), mem.get_s32("D", 8350))


def encoders(cell: Cell) -> tuple[float, ...]:
    return tuple(cell.encoder_in_command_pulses(a) for a in AXES)


def set_move(cell: Cell, target: tuple[int, ...], freqs_hz: tuple[int, ...]) -> None:
    """Targets D100-D107 and frequencies D200-D207 (low word first), then cmd_move."""
    mem = cell.memory
    for i in range(4):
        mem.set_s32("D", idx("target_x") + 2 * i, target[i])
        mem.set_s32("D", idx("freq_x") + 2 * i, freqs_hz[i])
    command(cell, "cmd_move")


def move_finished(cell: Cell) -> bool:
    return not flag(cell, "cmd_move") and flag(cell, "st_move_done") and not flag(cell, "st_moving")


def run(cell: Cell, done: Callable[[Cell], bool], max_scans: int) -> int:
    """Step until done(cell) (checked after each scan) or max_scans; returns the scans run."""
    for n in range(max_scans):
        if done(cell):
            return n
        cell.step(1)
    return max_scans


def move(cell: Cell, target: tuple[int, ...], freqs_hz: tuple[int, ...], max_s: float) -> int:
    set_move(cell, target, freqs_hz)
    n = run(cell, move_finished, int(max_s * 1e9) // SCAN_NS)
    assert move_finished(cell), f"move to {target} not finished after {max_s} s"
    return n


def reset(cell: Cell) -> list[bool]:
    """cmd_reset until it is taken and the alarm is gone (at most 1 s); returns Y014 (RES to
    the drives) per scan."""
    command(cell, "cmd_reset")
    res: list[bool] = []
    for _ in range(1_000):
        cell.step(1)
        res.append(bool(cell.memory.y[0o14]))
        if not flag(cell, "cmd_reset") and not flag(cell, "st_alarm"):
            break
    return res


def homed(cell: Cell) -> bool:
    return not flag(cell, "cmd_home") and flag(cell, "st_homed")


# ---- a homed cell, built once per test session ----
@functools.cache
def _homed_snapshot() -> dict[str, Any]:
    cell = make_cell(QUICK)
    command(cell, "cmd_home")
    run(cell, homed, 30_000)
    assert homed(cell), "the QUICK start did not home within 30 s"
    return cell.snapshot()


def homed_cell() -> Cell:
    """A fresh default cell restored to the (cached) state just after homing from QUICK."""
    cell = Cell(loads_cell(cell_text(QUICK), file="<test cell>"))
    cell.restore(copy.deepcopy(_homed_snapshot()))
    return cell


def homed_snapshot() -> dict[str, Any]:
    return copy.deepcopy(_homed_snapshot())
