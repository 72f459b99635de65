"""Interrupting a job and resuming it, in lockstep with the real cell (virtual time, no sleeps).

An HMI that dies mid-job leaves the PLC moving; `PlcClient.stop` (cmd_stop) stands the axes,
and `run_job(resume=True)` continues from the PLC's own state: the box counter D500, the
gripper sensor and the current values. The cell's own record of where it put boxes down
(`Cell.placements`, the robot's model, not the HMI) must show every planned box exactly once,
each at its planned place within the drives' in-position window PA10.
"""

from __future__ import annotations

import asyncio

import pytest

from cellspec.loader import load_cell
from emulator.cell import Cell
from hmi.client import PlcClient
from hmi.job import run_job
from hmi.links import LockstepLink
from hmi.plan import Job, plan_job
from hmi.resume import locate

PA10_PLS = 100  # MR-J4-A in-position range default (docs/hardware.md#mr-j4-a)
BOXES = 2


class Interrupted(Exception):
    """The HMI 'dies' here: nothing more is sent."""


class DyingLink(LockstepLink):
    """A lockstep link whose HMI dies once the cell's clock passes `die_at_s`."""

    def __init__(self, cell: Cell, die_at_s: float) -> None:
        super().__init__(cell)
        self.die_at_s = die_at_s

    async def sleep(self, seconds: float) -> None:
        await super().sleep(seconds)
        if self.now_s() > self.die_at_s:
            self.die_at_s = float("inf")
            raise Interrupted


def assert_each_box_placed_once(cell: Cell, job: Job) -> None:
    assert [p.box for p in cell.placements] == list(range(1, len(job.boxes) + 1))
    for placement, box in zip(cell.placements, job.boxes, strict=True):
        q = box.point("Q").joints.as_tuple()
        for i in range(4):
            assert abs(placement.command_pls[i] - q[i]) <= PA10_PLS, (box.number, "xyzw"[i])


# Moments after homing that land in box 1's way back from its place (Q2→P), box 2 held on its
# way up from the pick (P2→P1), box 2 held on P→Q2, and box 2's way back.
RESUME_MOMENTS_S = [13.0, 18.3]
STOP_MOMENTS_S = [16.0, 22.0]


def _die_during_job(cell: Cell, job: Job, after_homing_s: float) -> DyingLink:
    async def main() -> DyingLink:
        async with PlcClient(LockstepLink(cell)) as plc:
            await plc.home()
        link = DyingLink(cell, die_at_s=cell.now_ns / 1e9 + after_homing_s)
        async with PlcClient(link) as plc:
            with pytest.raises(Interrupted):
                await run_job(plc, job)
        return link

    return asyncio.run(main())


@pytest.mark.parametrize("after_homing_s", RESUME_MOMENTS_S)
def test_resume_after_the_hmi_died_mid_move_places_every_box_once(after_homing_s: float) -> None:
    """Issue 13 item 7: the HMI killed mid-box (the PLC finishes the move it was given)."""
    desc = load_cell()
    cell = Cell(desc)
    job = plan_job(desc, boxes=BOXES)
    link = _die_during_job(cell, job, after_homing_s)

    async def main() -> None:
        async with PlcClient(link) as plc:
            await link.sleep(5.0)  # nobody polls; the move in flight ends
            result = await run_job(plc, job, resume=True)
        assert result.boxes_placed_plc == BOXES  # D500 counts on from where it was
        assert result.resumed is not None and not result.resumed.finished

    asyncio.run(main())
    assert_each_box_placed_once(cell, job)


@pytest.mark.parametrize("after_homing_s", STOP_MOMENTS_S)
def test_stop_stands_the_axes_mid_segment_on_the_planned_path(after_homing_s: float) -> None:
    """What Ctrl-C does: cmd_stop, then the axes stand short of the target, on the segment's
    linked path, and stay there; `locate` finds that segment."""
    desc = load_cell()
    cell = Cell(desc)
    job = plan_job(desc, boxes=BOXES)
    link = _die_during_job(cell, job, after_homing_s)

    async def main() -> None:
        async with PlcClient(link) as plc:
            stopped = await plc.stop()
            assert not (stopped.flag("st_moving") or stopped.flag("st_homing"))
            xyz = stopped.positions_pls[:3]
            assert xyz not in {p.joints.as_tuple()[:3] for b in job.boxes for p in b.points}
            await link.sleep(1.0)
            assert (await plc.status()).positions_pls == stopped.positions_pls
            where = locate(
                job,
                boxes_placed=stopped.boxes_placed,
                holding=stopped.flag("st_gripped"),
                positions_pls=stopped.positions_pls,
            )
            assert where.step is not None and where.distance_pls <= 2.0
            assert "job interrupted" in where.describe()

    asyncio.run(main())


def test_resume_holding_a_box_at_p_carries_it_to_its_place() -> None:
    """The HMI dies right after a move completed (the PLC finishes a move it was given):
    box 2 held at P, D500 = 1; resume goes on with P→Q2 of box 2, not a new pick."""
    desc = load_cell()
    cell = Cell(desc)
    job = plan_job(desc, boxes=BOXES)

    async def main() -> None:
        async with PlcClient(LockstepLink(cell)) as plc:
            await plc.home()

            def die(p: object) -> None:
                if getattr(p, "box", 0) == 2 and getattr(p, "label", "") == "P→Q2":
                    raise Interrupted

            with pytest.raises(Interrupted):
                await run_job(plc, job, on_progress=die)
            st = await plc.status()
            assert st.flag("st_gripped") and st.boxes_placed == 1
            assert st.positions_pls == job.boxes[1].point("P").joints.as_tuple()
            where = locate(job, boxes_placed=1, holding=True, positions_pls=st.positions_pls)
            assert where.step is not None
            assert (where.step.box, where.step.segment.number) == (2, 5)
            assert "holding box 2" in where.describe()
            result = await run_job(plc, job, resume=True)
        assert result.boxes_placed_plc == BOXES
        assert result.moves == 6  # the rest of box 2 (segments 5-10)

    asyncio.run(main())
    assert_each_box_placed_once(cell, job)


def test_resume_refuses_a_count_beyond_the_job() -> None:
    job = plan_job(load_cell(), boxes=2)
    p = job.boxes[0].point("P").joints.as_tuple()
    with pytest.raises(Exception, match=r"counts 3 boxes placed \(D500\), this job has 2"):
        locate(job, boxes_placed=3, holding=False, positions_pls=p)


def test_a_finished_job_and_a_fresh_cell_say_so() -> None:
    job = plan_job(load_cell(), boxes=2)
    p = job.boxes[0].point("P").joints.as_tuple()
    assert "complete" in locate(job, boxes_placed=2, holding=False, positions_pls=p).describe()
    fresh = locate(job, boxes_placed=0, holding=False, positions_pls=(0, 0, 0, 0))
    assert fresh.step is None and "none under way" in fresh.describe()
    # the PLC's job_active says a job had started: then it was interrupted before box 1
    assert fresh.describe(active=True).startswith("job interrupted before its first box")


def test_after_a_stop_the_current_values_match_the_encoders() -> None:
    """A stop mid-move decelerates after the drive contacts dropped: the sign outputs hold
    until the pulses end, so every current value stays on its encoder (within PA10)."""
    desc = load_cell()
    cell = Cell(desc)
    job = plan_job(desc, boxes=BOXES)
    link = _die_during_job(cell, job, RESUME_MOMENTS_S[0])

    async def main() -> None:
        async with PlcClient(link) as plc:
            await plc.stop()
            await link.sleep(1.0)
            st = await plc.status()
        for i, a in enumerate("xyzw"):
            assert abs(cell.encoder_in_command_pulses(a) - st.positions_pls[i]) <= PA10_PLS, a

    asyncio.run(main())


@pytest.mark.parametrize("after_homing_s", STOP_MOMENTS_S)
def test_resume_after_a_stop_mid_move_places_every_box_once(after_homing_s: float) -> None:
    """Ctrl-C (cmd_stop) mid-segment, then resume: the current values the PLC resumes from
    are where the axes stand, so every box lands at its place."""
    desc = load_cell()
    cell = Cell(desc)
    job = plan_job(desc, boxes=BOXES)
    link = _die_during_job(cell, job, after_homing_s)

    async def main() -> None:
        async with PlcClient(link) as plc:
            await plc.stop()
            result = await run_job(plc, job, resume=True)
        assert result.boxes_placed_plc == BOXES

    asyncio.run(main())
    assert_each_box_placed_once(cell, job)
