"""A palletizing job, planned: per box the six points and the ten linked moves.

Planning follows the paper's order (section 1.2): the taught pulse coordinates of P, P2 and
box #1's Q give distance coordinates by `pulses_to_distance`; eq. 1 gives each box's Q in
distance coordinates; the intermediate points are placed in distance coordinates; every point
then goes to whole pulses by `distance_to_pulses` and `round_pls` (halves away from zero), and
every segment gets its per-axis frequencies by eqs. 17-18.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cellspec.description import CellDescription
from cellspec.errors import ConfigError, UnreachableError
from hmi.blame import blame
from hmi.kinematics import DistancePoint, JointPulses, Kinematics
from hmi.linkage import AXIS_NAMES, LinkedMove, link
from hmi.pallet import BoxSlot, box_positions_mm, box_slot
from hmi.path import SEGMENTS, chord_deviation_mm, point_set, sample_linked_path

ROUNDING_RULE = "nearest whole pulse, halves away from zero; w from the rounded y"


@dataclass(frozen=True, slots=True)
class PlannedPoint:
    """A point of the path: asked-for distance, whole pulses, where those pulses put the tool."""

    name: str
    target: DistancePoint
    joints: JointPulses
    reached: DistancePoint
    rounding_error_mm: float


@dataclass(frozen=True, slots=True)
class PlannedSegment:
    number: int  # 1..10
    start: str
    end: str
    action: str | None  # "grip" / "release" on arrival
    move: LinkedMove
    deviation_mm: float  # largest distance of the traced path from the straight chord


@dataclass(frozen=True, slots=True)
class BoxPlan:
    number: int
    slot: BoxSlot
    points: tuple[PlannedPoint, ...]
    segments: tuple[PlannedSegment, ...]
    direct_q2_q_deviation_mm: float  # what Q2→Q would trace without Q1

    def point(self, name: str) -> PlannedPoint:
        return next(p for p in self.points if p.name == name)


@dataclass(frozen=True, slots=True)
class Job:
    cell: CellDescription
    kinematics: Kinematics
    boxes: tuple[BoxPlan, ...]
    direct_p_p2_deviation_mm: float  # what P→P2 would trace without P1

    @property
    def duration_s(self) -> float:
        return sum(s.move.duration_s for b in self.boxes for s in b.segments)


def _planned(kin: Kinematics, name: str, target: DistancePoint, box: int) -> PlannedPoint:
    try:
        joints = kin.point_to_joints(target)
    except UnreachableError as exc:
        raise UnreachableError(f"box {box}, point {name}: {exc}") from exc
    reached = kin.joints_to_point(joints)
    return PlannedPoint(name, target, joints, reached, kin.rounding_error_mm(target, joints))


def _taught(kin: Kinematics, key: str, x: int, y: int, z: int, source: str) -> DistancePoint:
    try:
        return kin.joints_to_point(kin.joints_from_pulses(x, y, z))
    except UnreachableError as exc:
        raise ConfigError(f"taught point unreachable: {exc}", file=source, key=key) from exc


def plan_job(cell: CellDescription, boxes: int | None = None, samples: int = 257) -> Job:
    """Plan boxes 1..`boxes` (default: the whole pallet pattern). An unreachable point names
    the file's key that made it so, when one key alone does (hmi.blame)."""
    try:
        return _plan_job(cell, boxes, samples)
    except UnreachableError as exc:
        keys = blame(cell, lambda c: _plan_job(c, boxes, samples))
        if not keys:
            raise
        raise UnreachableError(
            f"{cell.source}: {' or '.join(keys)} makes a point unreachable "
            f"(with that key's default every point is reachable): {exc}"
        ) from exc


def _plan_job(cell: CellDescription, boxes: int | None, samples: int) -> Job:
    count = cell.pallet.count if boxes is None else boxes
    if not 1 <= count <= cell.pallet.count:
        raise ConfigError(
            f"value {count!r} breaks the rule: boxes must be 1..{cell.pallet.count} "
            "(rows × columns × layers)",
            file=cell.source,
            key="pallet",
        )
    kin = Kinematics.from_cell(cell)
    t = cell.teach
    src = cell.source
    start = _taught(kin, "teach.start", t.start.x_pls, t.start.y_pls, t.start.z_pls, src)
    pick = _taught(kin, "teach.pick", t.pick.x_pls, t.pick.y_pls, t.pick.z_pls, src)
    p1 = t.place_first
    first = _taught(kin, "teach.place_first", p1.x_pls, p1.y_pls, p1.z_pls, src)
    xs, ys, zs = box_positions_mm(cell.pallet, (first.x_mm, first.y_mm, first.z_mm))
    f_max, f_min = cell.motion.f_max_hz, cell.motion.f_min_hz
    plans = []
    for n in range(1, count + 1):
        place = DistancePoint(float(xs[n - 1]), float(ys[n - 1]), float(zs[n - 1]))
        pts = point_set(cell.path, start, pick, place, source=src, box=n).by_name()
        planned = {name: _planned(kin, name, pt, n) for name, pt in pts.items()}
        # The taught points are whole pulses already: keep them exactly as taught.
        planned["P"] = _exact(kin, "P", t.start.x_pls, t.start.y_pls, t.start.z_pls)
        planned["P2"] = _exact(kin, "P2", t.pick.x_pls, t.pick.y_pls, t.pick.z_pls)
        if n == 1:
            planned["Q"] = _exact(kin, "Q", p1.x_pls, p1.y_pls, p1.z_pls)
        segments = []
        for i, (a, b, action) in enumerate(SEGMENTS, start=1):
            move = link(planned[a].joints.as_tuple(), planned[b].joints.as_tuple(), f_max, f_min)
            dev = chord_deviation_mm(sample_linked_path(kin, move, samples))
            segments.append(PlannedSegment(i, a, b, action, move, dev))
        direct_q = link(
            planned["Q2"].joints.as_tuple(), planned["Q"].joints.as_tuple(), f_max, f_min
        )
        plans.append(
            BoxPlan(
                number=n,
                slot=box_slot(cell.pallet, n),
                points=tuple(planned[name] for name in ("P", "P1", "P2", "Q2", "Q1", "Q")),
                segments=tuple(segments),
                direct_q2_q_deviation_mm=chord_deviation_mm(
                    sample_linked_path(kin, direct_q, samples)
                ),
            )
        )
    direct_p = link(
        plans[0].point("P").joints.as_tuple(), plans[0].point("P2").joints.as_tuple(), f_max, f_min
    )
    return Job(
        cell=cell,
        kinematics=kin,
        boxes=tuple(plans),
        direct_p_p2_deviation_mm=chord_deviation_mm(sample_linked_path(kin, direct_p, samples)),
    )


def _exact(kin: Kinematics, name: str, x: int, y: int, z: int) -> PlannedPoint:
    joints = kin.joints_from_pulses(x, y, z)
    reached = kin.joints_to_point(joints)
    return PlannedPoint(name, reached, joints, reached, 0.0)


# ---------------------------------------------------------------------------- output
def _point_dict(p: PlannedPoint) -> dict[str, Any]:
    return {
        "name": p.name,
        "target_mm": [p.target.x_mm, p.target.y_mm, p.target.z_mm],
        "pulses": dict(zip(AXIS_NAMES, p.joints.as_tuple(), strict=True)),
        "reached_mm": [p.reached.x_mm, p.reached.y_mm, p.reached.z_mm],
        "rounding_error_mm": p.rounding_error_mm,
    }


def _segment_dict(s: PlannedSegment) -> dict[str, Any]:
    return {
        "number": s.number,
        "from": s.start,
        "to": s.end,
        "action": s.action,
        "moves": [
            {
                "axis": m.axis,
                "start_pls": m.start_pls,
                "target_pls": m.target_pls,
                "delta_pls": m.delta_pls,
                "freq_hz": m.freq_hz,
                "time_s": m.time_s,
            }
            for m in s.move.moves
        ],
        "ideal_time_s": s.move.ideal_time_s,
        "duration_s": s.move.duration_s,
        "arrival_spread_s": s.move.spread_s,
        "deviation_mm": s.deviation_mm,
    }


def job_to_dict(job: Job) -> dict[str, Any]:
    """Everything another program needs to check every number (JSON-able)."""
    cell, kin = job.cell, job.kinematics
    g, ax = cell.geometry, cell.axes
    return {
        "source": cell.source,
        "geometry": {"r_mm": g.r_mm, "rx_mm": g.rx_mm, "rz_mm": g.rz_mm, "rxy_mm": g.rxy_mm},
        "divs": {
            "x_div_pls_per_mm": kin.x_div,
            "y_div_pls_per_rad": kin.y_div,
            "z_div_pls_per_rad": kin.z_div,
            "w_div_pls_per_rad": kin.w_div,
            "wrist_ratio": ax.wrist_ratio,
        },
        "axes": {
            "x": {
                "lead_mm_per_rev": ax.x.lead_mm_per_rev,
                "pulses_per_rev": ax.x.pulses_per_rev,
                "travel_mm": [ax.x.travel_min_mm, ax.x.travel_max_mm],
            },
            **{
                name: {
                    "reducer_ratio": r.reducer_ratio,
                    "pulses_per_rev": r.pulses_per_rev,
                    "travel_deg": [r.travel_min_deg, r.travel_max_deg],
                }
                for name, r in (("y", ax.y), ("z", ax.z), ("w", ax.w))
            },
        },
        "pallet": {
            "rows": cell.pallet.rows,
            "columns": cell.pallet.columns,
            "layers": cell.pallet.layers,
            "lx_mm": cell.pallet.lx_mm,
            "ly_mm": cell.pallet.ly_mm,
            "lz_mm": cell.pallet.lz_mm,
        },
        "path": {
            "p1_z_mm": cell.path.p1_z_mm,
            "q1_z_mm": cell.path.q1_z_mm,
            "q1_clearance_mm": cell.path.q1_clearance_mm,
        },
        "motion": {"f_max_hz": cell.motion.f_max_hz, "f_min_hz": cell.motion.f_min_hz},
        "rounding_rule": ROUNDING_RULE,
        "direct_p_p2_deviation_mm": job.direct_p_p2_deviation_mm,
        "duration_s": job.duration_s,
        "boxes": [
            {
                "number": b.number,
                "slot": {"row": b.slot.row, "column": b.slot.column, "layer": b.slot.layer},
                "points": [_point_dict(p) for p in b.points],
                "segments": [_segment_dict(s) for s in b.segments],
                "direct_q2_q_deviation_mm": b.direct_q2_q_deviation_mm,
            }
            for b in job.boxes
        ],
    }


def job_to_text(job: Job) -> str:
    """The job for a person: per box the points, per segment the axis moves."""
    kin, cell = job.kinematics, job.cell
    g = cell.geometry
    out = [
        f"cell {cell.source}: R={g.r_mm} R_x={g.rx_mm} R_z={g.rz_mm} R_xy={g.rxy_mm} mm; "
        f"x_div={kin.x_div:.6g} pls/mm, y_div={kin.y_div:.6g}, z_div={kin.z_div:.6g}, "
        f"w_div={kin.w_div:.6g} pls/rad; f_max={cell.motion.f_max_hz} Hz",
        f"rounding: {ROUNDING_RULE}",
    ]
    for b in job.boxes:
        s = b.slot
        out.append("")
        out.append(f"box {b.number} (layer {s.layer + 1}, row {s.row + 1}, column {s.column + 1})")
        out.append(
            f"  {'pt':<3}{'x_mm':>10}{'y_mm':>10}{'z_mm':>10}"
            f"{'x_pls':>9}{'y_pls':>9}{'z_pls':>9}{'w_pls':>9}{'err_mm':>9}"
        )
        for p in b.points:
            j = p.joints
            out.append(
                f"  {p.name:<3}{p.target.x_mm:10.3f}{p.target.y_mm:10.3f}{p.target.z_mm:10.3f}"
                f"{j.x_pls:9d}{j.y_pls:9d}{j.z_pls:9d}{j.w_pls:9d}{p.rounding_error_mm:9.4f}"
            )
        for seg in b.segments:
            moves = "  ".join(f"{m.axis}{m.delta_pls:+d}@{m.freq_hz}Hz" for m in seg.move.moves)
            act = f"  [{seg.action}]" if seg.action else ""
            out.append(
                f"  {seg.number:>2} {seg.start + '→' + seg.end:<7} {seg.move.duration_s:7.3f} s"
                f"  spread {seg.move.spread_s * 1e6:7.1f} µs  dev {seg.deviation_mm:6.2f} mm"
                f"  {moves or '(no move)'}{act}"
            )
        out.append(
            f"  pallet side: Q2→Q direct would deviate {b.direct_q2_q_deviation_mm:.2f} mm; "
            f"via Q1 {max(b.segments[5].deviation_mm, b.segments[6].deviation_mm):.2f} mm"
        )
    first = job.boxes[0]
    out.append("")
    out.append(
        f"pick side: P→P2 direct would deviate {job.direct_p_p2_deviation_mm:.2f} mm from the "
        f"vertical; via P1 {first.segments[0].deviation_mm:.2f} mm (P→P1) and "
        f"{first.segments[1].deviation_mm:.2f} mm (P1→P2)"
    )
    out.append(f"job: {len(job.boxes)} boxes, {job.duration_s:.1f} s of motion (no ramps)")
    return "\n".join(out) + "\n"
