"""The paper's kinematics (section 2): distance coordinates ⇄ pulse coordinates.

Naming. The paper calls distance → pulses its "forward" solution (正运动学, eqs. 2-9) and
pulses → distance its "reverse" one (反运动学, eqs. 10-16). In robotics usage that is the other
way round (forward kinematics maps joint values to the tool position), so this module says
what each direction does: `distance_to_pulses` (the paper's forward, a robotics reader's
inverse kinematics) and `pulses_to_distance` (the paper's reverse, a robotics reader's forward
kinematics).

Frame (docs/kinematics.md derives it): origin O is the x front-limit point, where every pulse
coordinate is 0; there θ1 = θ2 = 0, x_dis = 0 and the tool point D is at (R + R_x, 0, −R_z).
The waist axis O_y is at x = −R_xy. With ρ = x_dis + R_x + R·cos θ1 + R_xy, the horizontal
distance O_y → D:  x_d = ρ·cos θ2 − R_xy,  y_d = ρ·sin θ2,  z_d = R·sin θ1 − R_z.

The paper prints two formulas for x_d: eq. 15 divides by cos θ2, eq. 16 (misnumbered "(6)")
multiplies by it. Eq. 16 is right; eq. 15 is the misprint (see `x_d_eq15_misprint`, kept only
so the tests can show it failing the round trip).

Everything is vectorized: scalars or numpy arrays of any (broadcastable) shape, no Python
loop over points. Results are float arrays (0-d for scalar input). Whole pulses for the wire
come from `round_pls` (half away from zero).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cellspec.description import Axes, CellDescription, Geometry, RotaryAxis
from cellspec.errors import UnreachableError
from cellspec.hardware import FX3U_POSITION_LIMIT_PLS

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike

# Travel limits are compared with this slack, so a point computed at exactly a limit is not
# refused for a last-bit float difference (1e-6 pulse ≈ 1e-9 mm on x).
_TOL_PLS = 1e-6
_MAX_LISTED = 5  # failing elements named in one message


class UnreachablePointsError(UnreachableError):
    """Some elements of a vectorized call are unreachable. `mask` has the input's shape and is
    True where an element failed; the message names the first few, with the limit broken."""

    def __init__(self, message: str, mask: npt.NDArray[np.bool_]) -> None:
        super().__init__(message)
        self.mask = mask

    @property
    def failed_indices(self) -> list[tuple[int, ...]]:
        return [tuple(int(i) for i in idx) for idx in np.argwhere(self.mask)]


@dataclass(frozen=True, slots=True)
class DistancePoint:
    """Distance coordinates of the tool point D, mm, in the frame above."""

    x_mm: float
    y_mm: float
    z_mm: float


@dataclass(frozen=True, slots=True)
class JointPulses:
    """Whole pulse coordinates of the four axes, as written to the PLC (w follows y)."""

    x_pls: int
    y_pls: int
    z_pls: int
    w_pls: int

    def as_tuple(self) -> tuple[int, int, int, int]:
        return (self.x_pls, self.y_pls, self.z_pls, self.w_pls)


def round_pls(value: ArrayLike) -> FloatArray:
    """The rounding rule for the wire: nearest whole pulse, halves away from zero (so +a and
    −a round symmetrically). Returns float arrays holding whole numbers."""
    v = np.asarray(value, dtype=np.float64)
    return np.asarray(np.copysign(np.floor(np.abs(v) + 0.5), v))


def x_d_eq15_misprint(
    geometry: Geometry, x_dis_mm: ArrayLike, theta1_rad: ArrayLike, theta2_rad: ArrayLike
) -> FloatArray:
    """The paper's eq. 15 as printed, x_d = (x_dis + R_x + R cos θ1 + R_xy)/cos θ2 − R_xy.
    Wrong (it divides where eq. 16 multiplies); only here so tests can show it failing."""
    g = geometry
    rho = np.asarray(x_dis_mm) + g.rx_mm + g.r_mm * np.cos(theta1_rad) + g.rxy_mm
    return np.asarray(rho / np.cos(theta2_rad) - g.rxy_mm)


@dataclass(frozen=True, slots=True)
class Kinematics:
    """The paper's two-plane solution for one cell (geometry and transmissions)."""

    geometry: Geometry
    axes: Axes

    @classmethod
    def from_cell(cls, cell: CellDescription) -> Kinematics:
        return cls(geometry=cell.geometry, axes=cell.axes)

    # ------------------------------------------------------------------ divs (eq. 9)
    @property
    def x_div(self) -> float:
        return self.axes.x.div_pls_per_mm

    @property
    def y_div(self) -> float:
        return self.axes.y.div_pls_per_rad

    @property
    def z_div(self) -> float:
        return self.axes.z.div_pls_per_rad

    @property
    def w_div(self) -> float:
        return self.axes.w.div_pls_per_rad

    # ------------------------------------------------------------- distance → pulses
    def distance_to_pulses(
        self, x_mm: ArrayLike, y_mm: ArrayLike, z_mm: ArrayLike, *, check: bool = True
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The paper's "forward" solution, eqs. 2-9: (x_d, y_d, z_d) mm → (x_pls, y_pls,
        z_pls), unrounded. With `check`, unreachable elements raise UnreachablePointsError."""
        g = self.geometry
        x = np.asarray(x_mm, dtype=np.float64)
        y = np.asarray(y_mm, dtype=np.float64)
        z = np.asarray(z_mm, dtype=np.float64)
        s1 = (z + g.rz_mm) / g.r_mm  # eqs. 3-4: sin θ1 = z_e / R, z_e = z_d + R_z
        u = x + g.rxy_mm  # x_d + R_xy, eqs. 6-7
        with np.errstate(invalid="ignore"):
            theta1 = np.arcsin(s1)  # eq. 4 (NaN where |s1| > 1)
        x_z = x - g.rx_mm - g.r_mm * np.cos(theta1)  # eq. 5
        hyp = np.hypot(u, y)  # O_y → D in the x-y plane
        x_y = hyp - u  # eq. 6
        theta2 = np.arctan2(y, u)  # eq. 7 (= atan(y_d/u) for u > 0, the reachable case)
        x_dis = x_z + x_y  # eq. 8
        x_pls = x_dis * self.x_div  # eq. 9
        y_pls = theta2 * self.y_div
        z_pls = theta1 * self.z_div
        if check:
            bad_domain = ~(np.abs(s1) <= 1.0)
            self._check(
                (x, y, z),
                (x_pls, y_pls, z_pls),
                extra=(
                    (bad_domain, "|z_d + R_z| > R (eq. 4: the arm cannot reach that height)"),
                    (~(u > 0.0), "x_d + R_xy ≤ 0 (eq. 7: at or behind the waist axis)"),
                ),
                unit="mm",
            )
        return np.asarray(x_pls), np.asarray(y_pls), np.asarray(z_pls)

    # ------------------------------------------------------------- pulses → distance
    def pulses_to_distance(
        self, x_pls: ArrayLike, y_pls: ArrayLike, z_pls: ArrayLike, *, check: bool = True
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The paper's "reverse" solution, eqs. 10-16 with eq. 16 for x_d: pulses → (x_d, y_d,
        z_d) mm. With `check`, pulses outside the axes' travel or the FX3U range raise."""
        g = self.geometry
        xp = np.asarray(x_pls, dtype=np.float64)
        yp = np.asarray(y_pls, dtype=np.float64)
        zp = np.asarray(z_pls, dtype=np.float64)
        theta1 = zp / self.z_div  # eq. 10
        z = g.r_mm * np.sin(theta1) - g.rz_mm  # eq. 11
        theta2 = yp / self.y_div  # eq. 12
        x_dis = xp / self.x_div  # eq. 9 inverted
        rho = x_dis + g.rx_mm + g.r_mm * np.cos(theta1) + g.rxy_mm
        x = rho * np.cos(theta2) - g.rxy_mm  # eq. 16 (printed as "(6)"); eq. 15 is wrong
        y = np.tan(theta2) * (x + g.rxy_mm)  # eq. 13 (= ρ·sin θ2)
        if check:
            self._check((xp, yp, zp), (xp, yp, zp), extra=(), unit="pls")
        return np.asarray(x), np.asarray(y), np.asarray(z)

    # ----------------------------------------------------------------- the wrist
    def wrist_pls(self, y_pls: ArrayLike) -> FloatArray:
        """w's pulse coordinate: the wrist turns by −θ2 so the gripper keeps its angle,
        w_pls = −θ2·w_div with θ2 = y_pls / y_div (eq. 12); unrounded."""
        return np.asarray(-(np.asarray(y_pls, dtype=np.float64) / self.y_div) * self.w_div)

    # ------------------------------------------------------------ scalar helpers
    def point_to_joints(self, point: DistancePoint) -> JointPulses:
        """One point to whole pulses on the wire (rounded by `round_pls`), w included."""
        xp, yp, zp = self.distance_to_pulses(point.x_mm, point.y_mm, point.z_mm)
        return self.joints_from_pulses(xp, yp, zp)

    def joints_from_pulses(
        self, x_pls: ArrayLike, y_pls: ArrayLike, z_pls: ArrayLike
    ) -> JointPulses:
        """Round x, y, z pulses and derive w from the rounded y (the waist angle really
        commanded), so the wrist compensates the angle the waist actually takes."""
        yr = int(round_pls(y_pls))
        return JointPulses(
            x_pls=int(round_pls(x_pls)),
            y_pls=yr,
            z_pls=int(round_pls(z_pls)),
            w_pls=int(round_pls(self.wrist_pls(yr))),
        )

    def joints_to_point(self, joints: JointPulses) -> DistancePoint:
        x, y, z = self.pulses_to_distance(joints.x_pls, joints.y_pls, joints.z_pls)
        return DistancePoint(float(x), float(y), float(z))

    def rounding_error_mm(self, point: DistancePoint, joints: JointPulses) -> float:
        """Distance between the point asked for and where the whole pulses put the tool."""
        reached = self.joints_to_point(joints)
        return math.dist(
            (point.x_mm, point.y_mm, point.z_mm), (reached.x_mm, reached.y_mm, reached.z_mm)
        )

    # ------------------------------------------------------------------ checks
    def _check(
        self,
        inputs: tuple[FloatArray, FloatArray, FloatArray],
        pulses: tuple[FloatArray, FloatArray, FloatArray],
        *,
        extra: tuple[tuple[npt.NDArray[np.bool_], str], ...],
        unit: str,
    ) -> None:
        """Raise UnreachablePointsError naming the first failing elements and their limits."""
        ax = self.axes
        xp, yp, zp = pulses
        wp = self.wrist_pls(yp)
        lim = FX3U_POSITION_LIMIT_PLS + 0.5  # a value rounding to ±999,999 is still in range
        deg = math.pi / 180.0
        rules: list[tuple[npt.NDArray[np.bool_], str]] = list(extra)

        def rot(axis: RotaryAxis, div: float) -> tuple[float, float]:
            return axis.travel_min_deg * deg * div, axis.travel_max_deg * deg * div

        x_lo, x_hi = ax.x.travel_min_mm * self.x_div, ax.x.travel_max_mm * self.x_div
        travel = (
            ("x", xp, x_lo, x_hi, f"x travel [{ax.x.travel_min_mm}, {ax.x.travel_max_mm}] mm"),
            ("y", yp, *rot(ax.y, self.y_div),
             f"y (waist) travel [{ax.y.travel_min_deg}, {ax.y.travel_max_deg}]°"),
            ("z", zp, *rot(ax.z, self.z_div),
             f"z (small arm) travel [{ax.z.travel_min_deg}, {ax.z.travel_max_deg}]°"),
            ("w", wp, *rot(ax.w, self.w_div),
             f"w (wrist, follows −θ2) travel [{ax.w.travel_min_deg}, {ax.w.travel_max_deg}]°"),
        )  # fmt: skip
        for name, value, lo, hi, text in travel:
            # NaN (outside eq. 4's domain, already named) compares False: not listed twice.
            rules.append(((value < lo - _TOL_PLS) | (value > hi + _TOL_PLS), f"beyond {text}"))
            rules.append(
                (np.abs(value) >= lim, f"{name} pulse coordinate beyond the FX3U range ±999,999")
            )
        shape = np.broadcast_shapes(*(a.shape for a in inputs), *(m.shape for m, _ in rules))
        failed = np.zeros(shape, dtype=bool)
        for mask, _ in rules:
            failed |= mask
        if not failed.any():
            return
        bx, by, bz = (np.broadcast_to(a, shape) for a in inputs)
        bp = [np.broadcast_to(a, shape) for a in (xp, yp, zp, wp)]
        lines = []
        for idx in np.argwhere(failed)[:_MAX_LISTED]:
            key = tuple(int(i) for i in idx)
            why = "; ".join(text for mask, text in rules if np.broadcast_to(mask, shape)[key])
            where = f"element {list(key)} " if shape else ""
            # .1f up to 1e9 (every sane coordinate), 6 digits beyond (a 1e308 mm arm)
            pls = ", ".join(
                f"{n}_pls={v[key]:.1f}" if abs(v[key]) < 1e9 else f"{n}_pls={v[key]:.6g}"
                for n, v in zip("xyzw", bp, strict=True)
            )
            lines.append(
                f"{where}(x={bx[key]:.6g}, y={by[key]:.6g}, z={bz[key]:.6g} {unit}; {pls}): {why}"
            )
        count = int(failed.sum())
        head = "point unreachable" if not shape else f"{count} of {failed.size} points unreachable"
        more = f"\n  ... and {count - _MAX_LISTED} more" if count > _MAX_LISTED else ""
        raise UnreachablePointsError(f"{head}:\n  " + "\n  ".join(lines) + more, failed)
