"""The whole 27-box job, driven through the register contract from Python (lockstep), once
per module: every box placed, each at its planned pulse coordinate and tool point.

Expected values come from the plan (hmi.plan.plan_job on the default cell description): the
place point Q of every box in pulses (x, y, z, w) and in distance coordinates (mm). The
tolerance on the pulses is where homing leaves each joint (≤ 2 creep pulses, see
test_cell_homing); on the tool point 0.1 mm (2 pulses of y at the pallet's ~1.5 m radius are
0.04 mm).
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from emulator.cell import Cell
from hmi.client import PlcClient
from hmi.plan import Job, plan_job
from tests.helpers.cell import (
    ACCEL_MS,
    AXES,
    GRIPPER_CLOSE_MS,
    alarm_code,
    flag,
    homed_cell,
    link_freqs,
)
from tests.helpers.plc import with_plc

HOMING_OFFSET_PLS = 2.1
TOOL_TOLERANCE_MM = 0.1


@dataclass
class JobRun:
    cell: Cell
    job: Job
    moves: int
    job_s: float  # virtual time from the first move to the last release


def drive_job() -> JobRun:
    """Home (the shared homed state), go to P, then every box's ten segments, gripping and
    releasing on arrival as the plan says."""
    cell = homed_cell()
    job = plan_job(cell.desc)
    t0 = cell.now_ns
    first = job.boxes[0].point("P").joints.as_tuple()

    async def drive(plc: PlcClient) -> tuple[int, int]:
        st = await plc.move(first, (50_000, 50_000, 50_000, 50_000), timeout_s=60.0)
        assert st.positions_pls == first  # from the origin to P
        t1 = cell.now_ns
        moves = 0
        for box in job.boxes:
            for seg in box.segments:
                m = seg.move
                st = await plc.move(
                    m.target_pls, link_freqs(m), timeout_s=60.0, expected_s=m.duration_s
                )
                assert st.positions_pls == m.target_pls, (box.number, seg.number)
                moves += 1
                if seg.action == "grip":
                    await plc.grip()
                elif seg.action == "release":
                    await plc.release()
        return moves, t1

    moves, t1 = with_plc(cell, drive)
    assert t1 > t0
    return JobRun(cell, job, moves, (cell.now_ns - t1) / 1e9)


@pytest.fixture(scope="module")
def job_run() -> JobRun:
    return drive_job()


def test_no_command_pulse_is_lost_during_the_job(job_run: JobRun) -> None:
    # RD stays on from homing to the last release: a pulse sent with RD off would count here
    start = homed_cell()
    for a in AXES:
        assert job_run.cell.drives[a].lost_command_pls == start.drives[a].lost_command_pls, a


def test_every_box_is_placed_and_counted(job_run: JobRun) -> None:
    cell = job_run.cell
    assert len(cell.placements) == 27
    assert [p.box for p in cell.placements] == list(range(1, 28))
    assert cell.memory.d[500] == 27  # boxes_placed (latched)
    assert cell.memory.d[40] == 27  # its copy in the poll block
    assert alarm_code(cell) == 0 and flag(cell, "st_homed")


@pytest.mark.parametrize("box", range(1, 28))
def test_each_box_is_placed_at_its_planned_pulse_coordinate(job_run: JobRun, box: int) -> None:
    placed = job_run.cell.placements[box - 1]
    q = job_run.job.boxes[box - 1].point("Q").joints.as_tuple()
    for axis, got, want in zip(AXES, placed.command_pls, q, strict=True):
        assert abs(got - want) <= HOMING_OFFSET_PLS, axis


@pytest.mark.parametrize("box", range(1, 28))
def test_each_box_is_placed_at_its_planned_tool_point(job_run: JobRun, box: int) -> None:
    placed = job_run.cell.placements[box - 1]
    q = job_run.job.boxes[box - 1].point("Q").target
    assert placed.tool_mm == pytest.approx((q.x_mm, q.y_mm, q.z_mm), abs=TOOL_TOLERANCE_MM)


def test_job_time_is_at_least_the_ramped_moves_and_the_gripper(job_run: JobRun) -> None:
    # every move takes at least N/f (eq. 17) + the 100 ms ramp; every grip and release waits
    # for the 150 ms gripper sensor
    job = job_run.job
    moves = [s.move for b in job.boxes for s in b.segments]
    assert job_run.moves == len(moves) == 270
    lower = sum(m.duration_s + ACCEL_MS / 1000 for m in moves if m.moves)
    lower += 2 * 27 * GRIPPER_CLOSE_MS / 1000
    assert lower <= job_run.job_s <= lower * 1.25
