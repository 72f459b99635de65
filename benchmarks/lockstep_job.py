"""The HMI's job runner (hmi.job.run_job) over an in-process cell in lockstep: home, then every
box, through the register contract as over Modbus, in virtual time. Used by the benchmarks.

The worst encoder error at a release is measured from the cell itself (the HMI cannot see the
encoders): when the runner reports the segment after a release, that release has happened.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass

from emulator.cell import Cell
from hmi.client import PlcClient
from hmi.job import JobResult, Progress, run_job
from hmi.links import LockstepLink
from hmi.plan import plan_job

SETTLE_FRACTION = 0.9  # most of a move is not polled (the scans run all the same)


@dataclass(slots=True)
class LockstepJob:
    result: JobResult
    homing_sim_s: float
    worst_release_error_pls: float


def run_lockstep_job(cell: Cell, boxes: int | None) -> LockstepJob:
    job = plan_job(cell.desc, boxes=boxes)
    worst = 0.0
    pending: tuple[int, ...] | None = None  # the targets of a segment that ends in a release

    def check(p: Progress) -> None:
        nonlocal worst, pending
        if pending is not None:
            for i, a in enumerate("xyzw"):
                worst = max(worst, abs(cell.encoder_in_command_pulses(a) - pending[i]))
            pending = None
        if p.box > 0 and p.segment <= len(job.boxes[p.box - 1].segments) and p.label != "done":
            seg = job.boxes[p.box - 1].segments[p.segment - 1]
            if seg.action == "release":
                pending = seg.move.target_pls

    async def main() -> tuple[JobResult, float]:
        async with PlcClient(LockstepLink(cell), settle_fraction=SETTLE_FRACTION) as plc:
            await plc.home()
            homed_s = cell.now_ns / 1e9
            return await run_job(plc, job, on_progress=check), homed_s

    result, homed_s = asyncio.run(main())
    return LockstepJob(result, homed_s, worst)
