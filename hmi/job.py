"""Run a pallet job on the PLC: the planned point-set path, box after box, over Modbus.

The plan (hmi.plan) gives every point's pulse coordinates and every segment's linked
frequencies (eqs. 17-18); this module sends them one move at a time through `PlcClient`,
grips at P2 and releases at Q (paper section 1.1), and checks after every move that the PLC's
current values are exactly the targets (absolute positioning leaves no accumulated error,
paper section 4). Any alarm, lost connection or wrong arrival stops the job: nothing is retried.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TextIO

from hmi.client import HmiError, PlcClient, Pulses4
from hmi.linkage import link
from hmi.plan import Job
from hmi.resume import Step, Where, locate, remaining_steps
from protocols import contract

MOVE_TIMEOUT_MIN_S = 10.0
GRIP_TIMEOUT_S = 10.0  # gripper close/open, sensor confirmed (the client's default)
MOVE_TIMEOUT_FACTOR = 3.0  # a move may take this many times its planned duration (ramps)


def move_timeout_s(duration_s: float, *, time_scale: float = 1.0) -> float:
    """Wall-clock allowance for a move planned to take `duration_s` of PLC time.
    `time_scale` is wall seconds per PLC second: 1 for a real FX3U, 1/speed for an emulator
    paced slower than real time (without it, a paced demo below 1/3× timed out)."""
    return max(MOVE_TIMEOUT_MIN_S, MOVE_TIMEOUT_FACTOR * duration_s) * max(1.0, time_scale)


@dataclass(frozen=True, slots=True)
class Progress:
    box: int  # 1-based; 0 while approaching the start point
    boxes: int
    segment: int  # 1..10 within the box
    label: str  # e.g. "P1→P2"
    elapsed_s: float


@dataclass(slots=True)
class JobResult:
    boxes_planned: int
    boxes_placed_plc: int = 0
    moves: int = 0
    wall_s: float = 0.0
    # largest |arrival spread| the linkage rounding leaves, planned (s)
    largest_planned_spread_s: float = 0.0
    arrivals: list[tuple[int, str, Pulses4]] = field(default_factory=list)
    resumed: Where | None = None  # where a resumed job found the cell


class ArrivalError(HmiError):
    """A move finished but the PLC's current values are not its targets."""


async def move_linked(
    plc: PlcClient,
    start: Pulses4,
    target: Pulses4,
    *,
    f_max_hz: int,
    f_min_hz: int,
    time_scale: float = 1.0,
) -> Pulses4:
    """One linked move from `start` to `target` (eqs. 17-18), checked on arrival."""
    lm = link(start, target, f_max_hz=f_max_hz, f_min_hz=f_min_hz)
    freqs: Pulses4 = tuple(lm.freq_hz(a) for a in contract.AXES)  # type: ignore[assignment]
    timeout = move_timeout_s(lm.duration_s, time_scale=time_scale)
    st = await plc.move(target, freqs, timeout_s=timeout, expected_s=lm.duration_s)
    if st.positions_pls != target:
        raise ArrivalError(
            f"move to {target} ended at {st.positions_pls} (PLC current values differ)"
        )
    return st.positions_pls


async def run_job(
    plc: PlcClient,
    job: Job,
    *,
    on_progress: Callable[[Progress], None] | None = None,
    time_scale: float = 1.0,
    resume: bool = False,
) -> JobResult:
    """Approach P from wherever the robot is, then run every box of the job.
    `time_scale`: wall seconds per PLC second, for the time-outs (see `move_timeout_s`).
    `resume`: continue an interrupted job from the PLC's own state (hmi.resume): the box
    counter D500 is kept, a held box is carried on to its place, and the job goes on from the
    segment the robot stands on."""
    t0 = time.monotonic()
    motion = job.cell.motion
    result = JobResult(boxes_planned=len(job.boxes))
    st = await plc.status()
    if not st.homed:
        raise HmiError("the robot is not homed: run `palletizer hmi home` first")
    here = st.positions_pls
    n = len(job.boxes)
    if resume:
        where = locate(
            job,
            boxes_placed=st.boxes_placed,
            holding=st.flag("st_gripped"),
            positions_pls=here,
        )
        result.resumed = where
        approach, steps = remaining_steps(job, where)
    else:
        await plc.clear_box_count()
        approach = True
        steps = [Step(b.number, s) for b in job.boxes for s in b.segments]
    await plc.set_job_active(True)  # latched: `status` tells an interrupted job from a done one

    def report(box: int, seg: int, label: str) -> None:
        if on_progress is not None:
            on_progress(Progress(box, n, seg, label, time.monotonic() - t0))

    async def go(start: Pulses4, target: Pulses4) -> Pulses4:
        result.moves += 1
        return await move_linked(
            plc,
            start,
            target,
            f_max_hz=motion.f_max_hz,
            f_min_hz=motion.f_min_hz,
            time_scale=time_scale,
        )

    start_p = job.boxes[0].point("P").joints.as_tuple() if job.boxes else here
    if approach and steps and here != start_p:
        report(0, 0, "→P")
        here = await go(here, start_p)
    for step in steps:
        seg = step.segment
        report(step.box, seg.number, f"{seg.start}→{seg.end}")
        if here != seg.move.target_pls:  # a resumed segment may be done already
            here = await go(here, seg.move.target_pls)
        result.largest_planned_spread_s = max(result.largest_planned_spread_s, seg.move.spread_s)
        result.arrivals.append((step.box, seg.end, here))
        if seg.action == "grip":
            await plc.grip(timeout_s=GRIP_TIMEOUT_S * max(1.0, time_scale))
        elif seg.action == "release":
            await plc.release(timeout_s=GRIP_TIMEOUT_S * max(1.0, time_scale))
        if seg.number == len(job.boxes[step.box - 1].segments):
            report(step.box, seg.number, "done")
    await plc.set_job_active(False)
    final = await plc.status()
    result.boxes_placed_plc = final.boxes_placed
    result.wall_s = time.monotonic() - t0
    return result


class ProgressBar:
    """A one-line progress bar: boxes done, current segment, elapsed. On a terminal it
    redraws in place; otherwise it prints one line per box (logs stay readable)."""

    def __init__(self, stream: TextIO | None = None, width: int = 30) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.tty = self.stream.isatty()
        self._last_box = -1

    def __call__(self, p: Progress) -> None:
        done = p.box - 1 + (1 if p.label == "done" else 0) if p.box else 0
        filled = int(self.width * done / p.boxes) if p.boxes else self.width
        bar = "#" * filled + "." * (self.width - filled)
        seg = "approach" if p.box == 0 else f"box {p.box}/{p.boxes} seg {p.segment}/10 {p.label}"
        line = f"[{bar}] {done}/{p.boxes} boxes  {seg}  {p.elapsed_s:6.1f} s"
        if self.tty:
            self.stream.write("\r" + line.ljust(self.width + 60))
            if p.label == "done" and p.box == p.boxes:
                self.stream.write("\n")
        elif p.label == "done" and p.box != self._last_box:
            self._last_box = p.box
            self.stream.write(line + "\n")
        self.stream.flush()
