"""The cell's state: latched memory across a power cycle, determinism across step chunking,
snapshot/restore, and the gripper's timing.

Expected values: the FX3U's latched ranges (docs/hardware.md#fx3u-devices: D200-D511 latched by
default, D0-D199
general, M0-M499 general), the register contract's alarm bits, and the gripper close time
(150 ms, R). Determinism: the same inputs give bit-identical state, whatever the chunking.
"""

from __future__ import annotations

import copy
import json
import pickle
import re
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellspec.errors import StateError
from emulator.cell import Cell
from tests.helpers.cell import (
    GRIPPER_CLOSE_MS,
    SCAN_NS,
    alarm_code,
    command,
    flag,
    homed_cell,
    homed_snapshot,
    move,
    positions,
    run,
    set_move,
)

NOT_HOMED_BIT = 1 << 5  # "move refused: not homed"


# ---- power cycle ------------------------------------------------------------------------
def test_power_cycle_keeps_latched_memory_and_requires_homing() -> None:
    cell = homed_cell()
    move(cell, (20_000, 1_000, -2_000, 3_000), (50_000, 2_500, 5_000, 7_500), max_s=2.0)
    cell.step(500)  # at rest
    mem = cell.memory
    mem.d[500] = 7  # boxes placed: latched (D200-D511)
    mem.set_s32("D", 100, 12_345)  # x target: general (D0-D199)
    shafts = [d.position_enc for d in cell.drives.values()]
    assert flag(cell, "st_homed")
    cell.power_off()
    cell.step(100)  # the power stays off for 100 ms
    cell.power_on()
    assert mem.d[500] == 7
    assert mem.get_s32("D", 100) == 0
    assert not flag(cell, "st_homed")  # M20 is general: homing required again
    cell.step(5)
    assert positions(cell) == (0, 0, 0, 0)  # the current values were lost
    assert mem.d[40] == 7  # boxes_placed_view copies D500 again
    set_move(cell, (20_000, 1_000, -2_000, 3_000), (50_000, 2_500, 5_000, 7_500))
    cell.step(5)
    assert alarm_code(cell) == NOT_HOMED_BIT and flag(cell, "st_alarm")
    assert not flag(cell, "cmd_move") and not flag(cell, "st_moving")
    cell.step(300)
    # the machine stood still across the cycle and did not take the refused move
    assert [d.position_enc for d in cell.drives.values()] == pytest.approx(shafts, abs=1)
    assert not any(cell.memory.m[m] for m in (8340, 8350, 8360))


def test_time_passes_but_nothing_moves_while_powered_off() -> None:
    cell = homed_cell()
    before = cell.snapshot()
    cell.power_off()
    res = cell.step(250)
    assert res.scans == before["scans"] + 250
    assert res.now_ns == before["now_ns"] + 250 * SCAN_NS
    assert cell.robot.snapshot() == before["robot"]


# ---- determinism ------------------------------------------------------------------------
def _start_move(cell: Cell) -> None:
    set_move(cell, (60_000, -20_000, 15_000, 20_000), (40_000, 13_333, 10_000, 13_333))


# the move (x: 60,000 pls at 40 kHz = 1.5 s, + the 100 ms ramp), then its settling
TOTAL_SCANS = 1_700


@settings(max_examples=4, deadline=None)
@given(st.lists(st.integers(min_value=1, max_value=400), min_size=1, max_size=12))
def test_chunking_does_not_change_the_state(chunks: list[int]) -> None:
    one, many = homed_cell(), homed_cell()
    _start_move(one)
    _start_move(many)
    one.step(TOTAL_SCANS)
    left = TOTAL_SCANS
    for c in chunks:
        if left <= 0:
            break
        many.step(min(c, left))
        left -= c
    if left > 0:
        many.run_until(time_ns=one.now_ns)
    assert many.now_ns == one.now_ns and many.scans == one.scans
    assert pickle.dumps(many.snapshot()) == pickle.dumps(one.snapshot())


def test_run_until_a_condition_stops_after_the_scan_that_met_it() -> None:
    a, b = homed_cell(), homed_cell()
    _start_move(a)
    _start_move(b)
    res = a.run_until(condition=lambda c: bool(c.memory.m[23]))  # st_move_done
    n = run(b, lambda c: bool(c.memory.m[23]), 5_000)
    assert res.scans == b.scans and n > 0
    assert pickle.dumps(a.snapshot()) == pickle.dumps(b.snapshot())


def test_snapshot_restore_continues_identically() -> None:
    original = homed_cell()
    _start_move(original)
    original.step(700)  # mid-move: ramps, droop, the 1PG busy
    snap = original.snapshot()
    # the CPU's idle-skip bits travel in the snapshot: some instructions idle, some running
    assert set(snap["cpu"]["scan_state"]["positioning_idle"][1::2]) == {"0", "1"}
    frozen = copy.deepcopy(snap)
    fresh = Cell()  # the default cell (its own [start]): restore replaces all of it
    fresh.restore(snap)
    assert pickle.dumps(fresh.snapshot()) == pickle.dumps(frozen)
    original.step(1_000)  # past the end of the move (1.6 s from its start)
    fresh.step(1_000)
    assert pickle.dumps(fresh.snapshot()) == pickle.dumps(original.snapshot())
    assert snap == frozen  # neither cell kept a reference into the snapshot
    assert positions(fresh) == (60_000, -20_000, 15_000, 20_000)


def test_restoring_a_snapshot_rewinds() -> None:
    cell = homed_cell()
    snap = homed_snapshot()
    _start_move(cell)
    cell.step(300)
    cell.restore(snap)
    assert positions(cell) == (0, 0, 0, 0) and not flag(cell, "st_moving")
    assert pickle.dumps(cell.snapshot()) == pickle.dumps(snap)


def test_a_snapshot_survives_json_and_continues_identically() -> None:
    original = homed_cell()
    _start_move(original)
    original.step(700)  # mid-move
    text = json.dumps(original.snapshot())  # plain data: JSON takes it as it is
    fresh = Cell()
    fresh.restore(json.loads(text))
    assert json.loads(text) == original.snapshot()
    original.step(1_000)
    fresh.step(1_000)
    # (compared as JSON text: exact floats, -0.0 included; pickle would also compare which
    # equal strings are the same object)
    assert json.dumps(fresh.snapshot()) == json.dumps(original.snapshot())
    assert positions(fresh) == (60_000, -20_000, 15_000, 20_000)


def _broken(snap: dict[str, Any], path: tuple[str, ...], value: Any) -> dict[str, Any]:
    bad = copy.deepcopy(snap)
    node = bad
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return bad


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "says"),
    [
        (("cpu", "memory", "d"), "00" * 5, "table 'd' has 5 bytes, not 17024"),
        (("cpu", "memory", "m"), "02" + "00" * 8511, "table 'm' has a bit not 0 or 1"),
        (("cpu", "memory", "x"), "not hex", "table 'x' is not a hex string"),
        (("cpu", "memory", "r"), _DELETE, "no table 'r'"),
        (("cpu", "scan_state", "edges"), "", "edge memories"),
        (("drives", "w"), {"name": "w"}, "drive w"),
        (("robot", "motor_enc"), [1, 2], "robot"),
        (("now_ns",), "soon", "malformed snapshot"),
    ],
)
def test_a_malformed_snapshot_is_refused_and_changes_nothing(
    path: tuple[str, ...], value: Any, says: str
) -> None:
    """Each part broken in turn, the later parts (drives, robot) after the earlier ones were
    already applied: StateError naming it, and the cell exactly as before, still running."""
    cell = homed_cell()
    _start_move(cell)
    cell.step(300)
    before = cell.snapshot()
    bad = _broken(homed_snapshot(), path, value)
    with pytest.raises(StateError, match=re.escape(says)):
        cell.restore(bad)
    assert pickle.dumps(cell.snapshot()) == pickle.dumps(before)
    twin = Cell()
    twin.restore(before)
    cell.step(1_500)
    twin.step(1_500)
    assert pickle.dumps(cell.snapshot()) == pickle.dumps(twin.snapshot())
    assert positions(cell) == (60_000, -20_000, 15_000, 20_000)


# ---- gripper ----------------------------------------------------------------------------
def test_gripper_sensor_follows_the_solenoid_after_the_close_time() -> None:
    cell = homed_cell()
    command(cell, "cmd_grip")
    closed_after = run(cell, lambda c: flag(c, "st_gripped"), 1_000)
    # the command is taken in scan 1, the sensor changes after 150 ms of solenoid ON and is
    # read at the next input refresh
    assert GRIPPER_CLOSE_MS <= closed_after <= GRIPPER_CLOSE_MS + 2
    assert cell.robot.held_box == 1
    command(cell, "cmd_release")
    opened_after = run(cell, lambda c: not flag(c, "st_gripped"), 1_000)
    assert GRIPPER_CLOSE_MS <= opened_after <= GRIPPER_CLOSE_MS + 2
    assert cell.memory.d[500] == 1  # a held box was released: counted
    assert [p.box for p in cell.placements] == [1]
