"""Where an interrupted job stands, from the PLC's own state alone, and what is left to do.

The HMI keeps no job file: the PLC's latched box counter (D500, counted by the program at each
release of a held box) says how many boxes are down, the gripper sensor (`st_gripped`) says
whether a box is held, and the current values say where on the planned path the robot stands.
A held box is box D500 + 1, somewhere on its segments from P2 (grip) to Q (release); with no
box held the robot is on the way back from box D500's place or on the way to box D500 + 1's
pick. `locate` picks the planned segment of those nearest to the current values (a move
stopped by `cmd_stop`, or left running when the HMI died, ends on its linked path, within the
ramps' spread); `remaining_steps` is then the rest of that segment, its grip or release, and
everything after it. A robot further than `ON_PATH_TOLERANCE_PLS` from every candidate is off
the path: with no box held the job approaches P as a fresh run does; holding a box it stops
(nobody knows a safe way back).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hmi.errors import HmiError
from hmi.plan import Job, PlannedSegment

Pulses4 = tuple[int, int, int, int]

# Pulse-space distance from a segment's linked path within which the robot counts as standing
# on it (ours): the axes' ramps bend a linked path by up to about f × t_acc / 2 (100 kHz ×
# 100 ms / 2 = 5,000 pulses), twice that for a stop in mid-ramp.
ON_PATH_TOLERANCE_PLS = 10_000.0

_HELD = range(3, 8)  # segments 3-7: P2→P1 … Q1→Q, a box in the gripper
_BEFORE_PICK = range(1, 3)  # P→P1, P1→P2
_AFTER_PLACE = range(8, 11)  # Q→Q1, Q1→Q2, Q2→P


@dataclass(frozen=True, slots=True)
class Step:
    """One planned segment still to run (its move, then its grip or release)."""

    box: int
    segment: PlannedSegment


@dataclass(frozen=True, slots=True)
class Where:
    """An interrupted job's state as the PLC shows it."""

    boxes_placed: int  # D500
    boxes_planned: int
    holding: bool  # st_gripped
    step: Step | None  # the segment the robot stands on; None: off the path
    distance_pls: float  # from that segment's linked path

    positions_pls: Pulses4 = (0, 0, 0, 0)  # the current values it was located from

    @property
    def finished(self) -> bool:
        """Every box placed and the robot back at P (or off the path, nothing held)."""
        placed = self.boxes_placed >= self.boxes_planned and not self.holding
        return placed and (self.step is None or self._at(self.step.segment.end))

    def _at(self, point: str) -> bool:
        """At the start or end named `point` of the segment it stands on (x, y, z)."""
        if self.step is None:
            return False
        move = self.step.segment.move
        pls = move.start_pls if point == self.step.segment.start else move.target_pls
        return self.positions_pls[:3] == pls[:3]

    @property
    def at_start(self) -> bool:
        """Between two boxes, at P (where a fresh box starts)."""
        if self.step is None or self.holding:
            return False
        seg = self.step.segment
        return seg.number == 1 and self._at("P")

    def describe(self, *, active: bool = False) -> str:
        """Where the job stands. `active`: the PLC says a job is under way (job_active), so a
        robot with nothing placed nor held is a job interrupted before its first box."""
        head = f"{self.boxes_placed} of {self.boxes_planned} boxes placed (PLC counter D500)"
        if self.finished:
            return f"job: {head}: complete"
        if self.boxes_placed == 0 and not self.holding and (self.step is None or self.at_start):
            if active:
                return (
                    "job interrupted before its first box (D500 = 0, no box held; "
                    "`palletizer hmi run --resume` starts it)"
                )
            return "job: none under way (D500 = 0, no box held)"
        if self.step is None:
            held = "holding a box, " if self.holding else ""
            return (
                f"job: {head}; {held}the robot is off the planned path "
                f"(more than {ON_PATH_TOLERANCE_PLS:,.0f} pulses from it)"
            )
        if self.at_start:
            return f"job: {head}; the robot waits at P (`palletizer hmi run --resume` continues)"
        seg = self.step.segment
        where = f"at {seg.start}" if self._at(seg.start) else f"on {seg.start}→{seg.end}"
        what = f"holding box {self.step.box}" if self.holding else f"box {self.step.box}"
        if self.boxes_placed >= self.boxes_planned:
            what = "all placed, on the way back to P"
        return (
            f"job interrupted: {head}; {what}, segment {seg.number}/10 {where} "
            "(`palletizer hmi run --resume` continues)"
        )


def _distance_to_segment(p: Pulses4, seg: PlannedSegment) -> float:
    """Pulse-space distance of x, y, z from the segment. w is left out: it follows y, and the
    shipped program's cmd_stop does not stop the FX2N-1PG (the wrist runs on to its target)."""
    a, b = seg.move.start_pls[:3], seg.move.target_pls[:3]
    ab = [bi - ai for ai, bi in zip(a, b, strict=True)]
    ap = [pi - ai for ai, pi in zip(a, p[:3], strict=True)]
    length2 = sum(v * v for v in ab)
    along = sum(u * v for u, v in zip(ab, ap, strict=True))
    t = 0.0 if length2 == 0 else min(1.0, max(0.0, along / length2))
    return math.dist(p[:3], [ai + t * v for ai, v in zip(a, ab, strict=True)])


def _candidates(job: Job, boxes_placed: int, holding: bool) -> list[Step]:
    """The segments the robot can stand on, in path order."""
    steps: list[Step] = []
    if holding:
        box = job.boxes[boxes_placed]
        return [Step(box.number, s) for s in box.segments if s.number in _HELD]
    if boxes_placed >= 1:
        box = job.boxes[boxes_placed - 1]
        steps += [Step(box.number, s) for s in box.segments if s.number in _AFTER_PLACE]
    if boxes_placed < len(job.boxes):
        box = job.boxes[boxes_placed]
        steps += [Step(box.number, s) for s in box.segments if s.number in _BEFORE_PICK]
    return steps


def locate(job: Job, *, boxes_placed: int, holding: bool, positions_pls: Pulses4) -> Where:
    """Where the job stands (see the module docstring). Raises `HmiError` when the PLC's count
    does not fit this job (more boxes counted than planned, or a box held after the last)."""
    n = len(job.boxes)
    if boxes_placed > n or (holding and boxes_placed >= n):
        held = " and holds a box" if holding else ""
        raise HmiError(
            f"the PLC counts {boxes_placed} boxes placed (D500){held}, this job has {n}: "
            "it is not this job's state (run without --resume to start over)"
        )
    best: Step | None = None
    best_d = math.inf
    for step in _candidates(job, boxes_placed, holding):
        d = _distance_to_segment(positions_pls, step.segment)
        if d <= best_d:  # ties go to the later segment: a segment's end is the next one's start
            best, best_d = step, d
    if best is not None and best_d > ON_PATH_TOLERANCE_PLS:
        best = None
    distance = best_d if best is not None else math.inf
    return Where(boxes_placed, n, holding, best, distance, positions_pls)


def remaining_steps(job: Job, where: Where) -> tuple[bool, list[Step]]:
    """(approach P first, the steps left). Off the path with a box held: `HmiError`."""
    if where.step is None:
        if where.holding:
            raise HmiError(
                "a box is held but the robot is off the planned path: put the box down by hand "
                "(`palletizer hmi move`, `release`) and resume"
            )
        rest = [Step(b.number, s) for b in job.boxes[where.boxes_placed :] for s in b.segments]
        return True, rest
    steps = [Step(b.number, s) for b in job.boxes for s in b.segments]
    first = steps.index(where.step)
    return False, steps[first:]
