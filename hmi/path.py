"""The point-set path (paper section 1.1) and how straight linked motion really runs.

One cycle for box n is ten segments, P→P1→P2→P1→P→Q2→Q1→Q→Q1→Q2→P: grip at P2, release at Q.
P (start) and P2 (pick) are taught; Q is box n's place point (eq. 1). The intermediate points:
P1 above P2 at the configured height (the paper: "z coordinate 0", read as the arm
horizontal, see cell.toml), Q1 above Q likewise (and at least the clearance above Q), Q2 above
Q at the start height.

Linked motion is a straight line in pulse space, not in space: between two points the tool
traces an arc. `sample_linked_path` samples the Cartesian path of a `LinkedMove` (each axis at
its own constant frequency, so an axis that arrives early waits), and `chord_deviation_mm`
measures its largest distance from the straight line between the segment's ends (vertical for
P→P1→P2). The paper's argument for P1 is that this is much smaller via P1 than direct.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cellspec.description import PathHeights
from cellspec.errors import ConfigError
from hmi.kinematics import DistancePoint, FloatArray, Kinematics
from hmi.linkage import AXIS_NAMES, LinkedMove

POINT_NAMES = ("P", "P1", "P2", "Q2", "Q1", "Q")
# (from, to, action at arrival): the ten segments of section 1.1.
SEGMENTS: tuple[tuple[str, str, str | None], ...] = (
    ("P", "P1", None),
    ("P1", "P2", "grip"),
    ("P2", "P1", None),
    ("P1", "P", None),
    ("P", "Q2", None),
    ("Q2", "Q1", None),
    ("Q1", "Q", "release"),
    ("Q", "Q1", None),
    ("Q1", "Q2", None),
    ("Q2", "P", None),
)
DEFAULT_SAMPLES = 257


@dataclass(frozen=True, slots=True)
class PointSet:
    """The six points of one cycle, distance coordinates (mm)."""

    p: DistancePoint
    p1: DistancePoint
    p2: DistancePoint
    q2: DistancePoint
    q1: DistancePoint
    q: DistancePoint

    def by_name(self) -> dict[str, DistancePoint]:
        return dict(
            zip(POINT_NAMES, (self.p, self.p1, self.p2, self.q2, self.q1, self.q), strict=True)
        )


def point_set(
    heights: PathHeights, start: DistancePoint, pick: DistancePoint, place: DistancePoint,
    *, source: str | None = None, box: int = 1,
) -> PointSet:  # fmt: skip
    """Place P1, Q1, Q2 by the rules above; the heights must order P2 < P1 < P and Q < Q1 < Q2."""
    p1 = DistancePoint(pick.x_mm, pick.y_mm, heights.p1_z_mm)
    q1_z = max(heights.q1_z_mm, place.z_mm + heights.q1_clearance_mm)
    q1 = DistancePoint(place.x_mm, place.y_mm, q1_z)
    q2 = DistancePoint(place.x_mm, place.y_mm, start.z_mm)
    if not pick.z_mm < p1.z_mm < start.z_mm:
        raise ConfigError(
            f"value {heights.p1_z_mm!r} breaks the rule: P1 must lie between the pick point "
            f"P2 (z = {pick.z_mm:.3f} mm) and the start point P (z = {start.z_mm:.3f} mm)",
            file=source,
            key="path.p1_z_mm",
        )
    if not place.z_mm < q1_z < q2.z_mm:
        raise ConfigError(
            f"value {heights.q1_z_mm!r} breaks the rule: box {box}'s Q1 (z = {q1_z:.3f} mm, "
            f"at least q1_clearance_mm above Q at z = {place.z_mm:.3f} mm) must lie below Q2 at "
            f"the start height (z = {q2.z_mm:.3f} mm)",
            file=source,
            key="path.q1_z_mm",
        )
    return PointSet(p=start, p1=p1, p2=pick, q2=q2, q1=q1, q=place)


def sample_linked_path(
    kin: Kinematics, move: LinkedMove, samples: int = DEFAULT_SAMPLES
) -> FloatArray:
    """(samples, 3) tool positions in mm along a linked move, evenly in time from start to
    the last arrival. Each axis runs at its frequency and stops at its target."""
    t = np.linspace(0.0, move.duration_s, samples)
    pulses = np.empty((len(AXIS_NAMES), samples))
    for i, axis in enumerate(AXIS_NAMES):  # four axes, not a loop over points
        pulses[i] = move.start_pls[i]
        m = move.move(axis)
        if m is not None:
            pulses[i] += np.sign(m.delta_pls) * np.minimum(m.freq_hz * t, abs(m.delta_pls))
    x, y, z = kin.pulses_to_distance(pulses[0], pulses[1], pulses[2], check=False)
    return np.stack([x, y, z], axis=-1)


def chord_deviation_mm(path_mm: FloatArray) -> float:
    """Largest distance of the sampled path from the straight segment joining its ends."""
    a, b = path_mm[0], path_mm[-1]
    ab = b - a
    length2 = float(ab @ ab)
    if length2 == 0.0:
        return float(np.max(np.linalg.norm(path_mm - a, axis=-1)))
    s = np.clip((path_mm - a) @ ab / length2, 0.0, 1.0)
    nearest = a + s[:, None] * ab
    return float(np.max(np.linalg.norm(path_mm - nearest, axis=-1)))
