"""The 4-axis palletizing robot's mechanics: transmissions, switches, tool point D, gripper.

The drives' shaft positions come in (encoder pulses); out come the joints, the switch states
the PLC reads (DOG near-point and the limit switches) and where the gripper centre D is in
millimetres. Joint 0 is at a whole motor revolution (a Z-phase) on every axis, and the default
DOG ends half a revolution before it, so a zero return that stops at the first Z-phase past
the DOG's rear end lands on joint 0.

Tool point (paper section 2, fig. 3-4): the slide carries the small-arm pivot A to x_mm; the
small arm (radius R) turns by θ1 (the z joint) about A to B'; the wrist linkage keeps the tool
vertical, so D = B' + (R_x, −R_z) in the arm's vertical plane (eq. 3); the whole arm plane
turns by θ2 (the y joint) about the waist axis O_y, which stands at x = −R_xy (eq. 6-7).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from cellspec.description import Axes, Geometry, LinearAxis, RotaryAxis
from cellspec.errors import ConfigError, StateError
from emulator.drive.params import ENCODER_PULSES_PER_REV  # the motors' encoders

AXES = ("x", "y", "z", "w")  # the robot's four axes, motor order (the one definition)
SWITCH_NAMES = ("dog", "limit_min", "limit_max")  # the fields of SwitchStates
# Default placement in Z-phase pitches (one motor revolution, in joint units), all R; see
# docs/drive.md "Switch placement". DSZR stops at the first Z phase past the DOG's rear end
# (docs/hardware.md#positioning-instructions), so the DOG spans +0.5..+0.9 pitch beyond joint 0
# (x, 20 mm lead: +10..+18 mm): its rear end half a revolution before joint 0, as Mitsubishi
# advises, and 0.4 pitch long: from the far side a DSZR at 50 kHz with 10,000 pls/rev lags
# 0.135 pitch (droop v/Kp), the DOG is seen up to a scan late (0.05 pitch at 10 ms) and
# slowing to 1 kHz creep takes 0.125 pitch, so it creeps before the rear end (0.31 < 0.4). The limit
# switches trip 0.25 pitch outside the working travel (celldesc travel_*), beyond the home,
# the hard stops sit 1 pitch outside it: room for the droop (0.27 pitch at 100 kHz) after a
# PLC stops at a limit switch.
DOG_NEAR_PITCH = 0.5  # the DOG's origin-side (rear) end, pitches beyond joint 0
DOG_FAR_PITCH = 0.9  # its far (front) end, where a return from the far side meets it
LIMIT_OUTSIDE_PITCH = 0.25
HARD_STOP_OUTSIDE_PITCH = 1.0


@dataclass(frozen=True, slots=True)
class AxisSwitches:
    """One axis's switches and hard stops in joint units (mm for x, degrees for y/z/w). The
    DOG is ON for dog_min ≤ joint ≤ dog_max; the min (max) limit switch is ON when
    joint < limit_min (joint > limit_max): front/rear for x, reverse/forward for the rotary
    axes. The joint cannot pass hard_min/hard_max (a crash)."""

    dog_min: float
    dog_max: float
    limit_min: float
    limit_max: float
    hard_min: float
    hard_max: float

    def validate(self, axis: str) -> None:
        """hard_min < limit_min < dog_max < limit_max < hard_max and hard_min ≤ dog_min <
        dog_max: the DOG may reach over the min limit to the hard stop (a half-travel cam)."""
        order = (self.hard_min, self.limit_min, self.dog_max, self.limit_max, self.hard_max)
        ok = all(a < b for a, b in itertools.pairwise(order))
        if not (ok and self.hard_min <= self.dog_min < self.dog_max):
            raise ConfigError(
                "need hard_min < limit_min < dog_max < limit_max < hard_max and "
                "hard_min ≤ dog_min < dog_max, got "
                f"hard_min={self.hard_min}, limit_min={self.limit_min}, dog_min={self.dog_min}, "
                f"dog_max={self.dog_max}, limit_max={self.limit_max}, hard_max={self.hard_max}",
                key=f"switches.{axis}",
            )


@dataclass(frozen=True, slots=True)
class SwitchLayout:
    x: AxisSwitches
    y: AxisSwitches
    z: AxisSwitches
    w: AxisSwitches

    def __post_init__(self) -> None:
        for name in AXES:
            getattr(self, name).validate(name)

    @classmethod
    def default(cls, axes: Axes) -> SwitchLayout:
        """DOG just beyond joint 0, limits and hard stops outside the travel, in pitches (R)."""

        def place(pitch: float, lo: float, hi: float) -> AxisSwitches:
            limit, hard = LIMIT_OUTSIDE_PITCH * pitch, HARD_STOP_OUTSIDE_PITCH * pitch
            return AxisSwitches(
                dog_min=DOG_NEAR_PITCH * pitch,
                dog_max=DOG_FAR_PITCH * pitch,
                limit_min=lo - limit,
                limit_max=hi + limit,
                hard_min=lo - hard,
                hard_max=hi + hard,
            )

        x = axes.x
        rot = {n: getattr(axes, n) for n in ("y", "z", "w")}
        return cls(
            x=place(x.lead_mm_per_rev, x.travel_min_mm, x.travel_max_mm),
            **{
                n: place(360.0 / a.reducer_ratio, a.travel_min_deg, a.travel_max_deg)
                for n, a in rot.items()
            },
        )


@dataclass(frozen=True, slots=True)
class Joints:
    x_mm: float
    y_rad: float
    z_rad: float
    w_rad: float


@dataclass(frozen=True, slots=True)
class SwitchStates:
    """DOG and limit switch states of one axis (True = actuated)."""

    dog: bool
    limit_min: bool
    limit_max: bool


@dataclass(slots=True)
class RobotState:
    motor_enc: list[int] = field(default_factory=lambda: [0, 0, 0, 0])  # x, y, z, w shafts
    crashed: list[bool] = field(default_factory=lambda: [False] * 4)  # latched per axis
    gripper_closed: bool = False
    held_box: int | None = None


def rotate_about_vertical(vec: tuple[float, float, float], angle_rad: float) -> tuple[float, ...]:
    """Rotate a vector by angle_rad about +z (counter-clockwise seen from above)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return (c * vec[0] - s * vec[1], s * vec[0] + c * vec[1], vec[2])


class Robot:
    """The robot's mechanics, driven by the four shaft positions."""

    def __init__(
        self, geometry: Geometry, axes: Axes, switches: SwitchLayout | None = None
    ) -> None:
        self.geometry = geometry
        self.axes = axes
        self.switch_layout = switches if switches is not None else SwitchLayout.default(axes)
        self._s = RobotState()
        # Every switch point and hard stop in shaft units (encoder pulses), computed once:
        # the cell asks for the switches every scan, and comparing integers is cheap.
        self._enc_points = tuple(
            tuple(v * scale for v in (sw.dog_min, sw.dog_max, sw.limit_min, sw.limit_max,
                                      sw.hard_min, sw.hard_max))
            for sw, scale in zip(
                (self.switch_layout.x, self.switch_layout.y, self.switch_layout.z,
                 self.switch_layout.w),
                _enc_per_joint_unit(axes),
                strict=True,
            )
        )  # fmt: skip
        # Per axis, the whole encoder positions at which a switch or the hard-stop test may
        # change (between c − 1 and c): a shaft that stays inside its band [lo, hi) of these
        # cuts changes no switch and cannot crash, so set_motor_positions() is a range test
        # (it runs every scan) and the states are recomputed only when a band is left.
        self._cuts = tuple(_cuts(p) for p in self._enc_points)
        self._bands: tuple[int | float, ...] = ()
        self.switch_states: tuple[SwitchStates, SwitchStates, SwitchStates, SwitchStates]
        """x, y, z, w switch states for the current shaft positions (the cell reads them
        every scan); `switches()` is the same by axis name."""
        self._stuck: dict[tuple[int, str], bool] = {}  # fault: (axis, switch) held at a level
        self._rebase()

    # ---- transmissions -----------------------------------------------------------------
    def set_motor_positions(self, x_enc: int, y_enc: int, z_enc: int, w_enc: int) -> None:
        """New shaft positions (encoder pulses). A joint past its travel sits at the hard
        stop: it is clamped there and the axis is flagged as crashed (latched)."""
        self._s.motor_enc = [x_enc, y_enc, z_enc, w_enc]
        b = self._bands
        if not (
            b and b[0] <= x_enc < b[1] and b[2] <= y_enc < b[3] and b[4] <= z_enc < b[5]
            and b[6] <= w_enc < b[7]
        ):  # fmt: skip
            self._rebase()

    def _rebase(self) -> None:
        """Switch states, crash flags and bands for the current shaft positions."""
        s = self._s
        states, bands = [], []
        for k, enc in enumerate(s.motor_enc):
            p = self._enc_points[k]
            if not p[4] <= enc <= p[5]:
                s.crashed[k] = True
            states.append(_STATES[(p[0] <= enc <= p[1], enc < p[2], enc > p[3])])
            cuts = self._cuts[k]
            bands.append(max((c for c in cuts if c <= enc), default=-math.inf))
            bands.append(min((c for c in cuts if c > enc), default=math.inf))
        if self._stuck:
            for (k, name), level in self._stuck.items():
                states[k] = replace(states[k], **{name: level})
        self.switch_states = (states[0], states[1], states[2], states[3])
        self._bands = tuple(bands)

    def _raw_joint_units(self) -> tuple[float, float, float, float]:
        """Joints in mm / degrees straight from the shafts (unclamped)."""
        n = ENCODER_PULSES_PER_REV
        x_enc, y_enc, z_enc, w_enc = self._s.motor_enc
        a = self.axes
        return (
            x_enc / n * a.x.lead_mm_per_rev,  # lead screw: one lead per motor revolution
            rotary_deg(y_enc, a.y),
            rotary_deg(z_enc, a.z),
            rotary_deg(w_enc, a.w),
        )

    def _limits(self) -> tuple[tuple[float, float], ...]:
        """The hard stops per axis (joint units)."""
        lay = self.switch_layout
        return tuple((sw.hard_min, sw.hard_max) for sw in (lay.x, lay.y, lay.z, lay.w))

    def _beyond(self) -> list[bool]:
        raw = self._raw_joint_units()
        return [not lo <= v <= hi for v, (lo, hi) in zip(raw, self._limits(), strict=True)]

    def joints(self) -> Joints:
        """Joint positions (clamped at the hard stops): x in mm, y/z/w in radians."""
        raw = self._raw_joint_units()
        x, y, z, w = (min(max(v, lo), hi) for v, (lo, hi) in zip(raw, self._limits(), strict=True))
        return Joints(x, math.radians(y), math.radians(z), math.radians(w))

    def beyond_travel(self) -> dict[str, bool]:
        """Axes whose shaft is now past a hard stop (the joint is held at the stop)."""
        return dict(zip(AXES, self._beyond(), strict=True))

    def crashed(self) -> dict[str, bool]:
        """Axes that have hit a hard stop since the last clear_crash() (latched)."""
        return dict(zip(AXES, self._s.crashed, strict=True))

    def clear_crash(self) -> None:
        self._s.crashed = [False] * 4
        self._bands = ()  # an axis still beyond its stop is flagged again at the next move

    # ---- tool point --------------------------------------------------------------------
    def tool_point_mm(self) -> tuple[float, float, float]:
        """Gripper centre D in the robot frame (origin O, mm), built as rigid vectors."""
        g, j = self.geometry, self.joints()
        # In the arm's vertical plane, from the waist axis O_y (radial, tangential, up):
        pivot_a = (g.rxy_mm + j.x_mm, 0.0, 0.0)  # A: x_mm along the slide from O
        arm = (g.r_mm * math.cos(j.z_rad), 0.0, g.r_mm * math.sin(j.z_rad))  # A → B'
        tool = (g.rx_mm, 0.0, -g.rz_mm)  # B' → D, kept vertical by the linkage (eq. 3)
        in_plane = tuple(p + q + r for p, q, r in zip(pivot_a, arm, tool, strict=True))
        turned = rotate_about_vertical((in_plane[0], in_plane[1], in_plane[2]), j.y_rad)
        return (turned[0] - g.rxy_mm, turned[1], turned[2])  # O_y stands at x = −R_xy

    def gripper_heading_rad(self) -> float:
        """The gripper's absolute angle about the vertical: waist plus wrist. It stays 0 when
        the wrist follows w = −θ2 (w pulses = y pulses × Axes.wrist_ratio)."""
        j = self.joints()
        return j.y_rad + j.w_rad

    # ---- switches ----------------------------------------------------------------------
    def switches(self) -> dict[str, SwitchStates]:
        """DOG and limit switch states per axis, from the (unclamped) joint positions."""
        return dict(zip(AXES, self.switch_states, strict=True))

    def switch_bands(self) -> tuple[tuple[int | float, int | float], ...]:
        """Per axis x, y, z, w the band [lo, hi) of shaft positions (enc) inside which no
        switch changes and no crash is flagged (±inf: no switch point that side): while
        every shaft stays in its band, set_motor_positions() changes nothing the PLC reads.
        Empty bands (0, 0) while the next move must work the states out afresh (clear_crash)."""
        b = self._bands or (0, 0) * 4
        return ((b[0], b[1]), (b[2], b[3]), (b[4], b[5]), (b[6], b[7]))

    # ---- gripper -----------------------------------------------------------------------
    @property
    def gripper_closed(self) -> bool:
        return self._s.gripper_closed

    @property
    def held_box(self) -> int | None:
        return self._s.held_box

    def close_gripper(self, box_id: int | None = None) -> None:
        """Close the gripper, holding box_id (None: closed on nothing)."""
        if self._s.gripper_closed:
            raise StateError(f"gripper already closed (holding {self._s.held_box})")
        self._s.gripper_closed, self._s.held_box = True, box_id

    def open_gripper(self) -> int | None:
        """Open the gripper; returns the box it released (or None)."""
        released = self._s.held_box
        self._s.gripper_closed, self._s.held_box = False, None
        return released

    def stick_switch(self, axis: str, switch: str, level: bool | None) -> None:
        """Fault: hold one switch (`dog`, `limit_min`, `limit_max` of axis x, y, z or w) at
        `level` (True = actuated) whatever the joint does, or free it again (None). A fault
        condition, like a broken cable: snapshot() keeps the robot's state, not it."""
        if axis not in AXES or switch not in SWITCH_NAMES:
            raise StateError(
                f"robot: no switch {axis}_{switch} (axes {', '.join(AXES)}; "
                f"switches {', '.join(SWITCH_NAMES)})"
            )
        key = (AXES.index(axis), switch)
        if level is None:
            self._stuck.pop(key, None)
        else:
            self._stuck[key] = level
        self._rebase()

    # ---- snapshot ----------------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        return asdict(self._s)

    def restore(self, data: dict[str, Any]) -> None:
        """Replace the state with a snapshot(); StateError (nothing changed) if malformed."""
        try:
            state = RobotState(**data)
            ok = (
                len(state.motor_enc) == 4
                and all(isinstance(v, int) and not isinstance(v, bool) for v in state.motor_enc)
                and len(state.crashed) == 4
                and all(isinstance(v, bool) for v in state.crashed)
                and isinstance(state.gripper_closed, bool)
                and (state.held_box is None or isinstance(state.held_box, int))
            )
        except TypeError as err:
            raise StateError(f"robot restore: malformed snapshot ({err})") from None
        if not ok:
            raise StateError(f"robot restore: malformed snapshot {data!r}")
        self._s = RobotState(
            list(state.motor_enc), list(state.crashed), state.gripper_closed, state.held_box
        )
        self._rebase()


def _cuts(points: tuple[float, ...]) -> tuple[int, ...]:
    """The whole positions c where a test on (dog_min, dog_max, limit_min, limit_max,
    hard_min, hard_max) can differ between c − 1 and c: dog_min ≤ e ≤ dog_max,
    e < limit_min, e > limit_max, hard_min ≤ e ≤ hard_max, for whole e."""
    dog_min, dog_max, lim_min, lim_max, hard_min, hard_max = points
    lower = (dog_min, lim_min, hard_min)  # tests true from ceil(p) up (or below it)
    upper = (dog_max, lim_max, hard_max)  # tests true up to floor(p)
    return tuple(
        sorted(
            {math.ceil(p) for p in lower if math.isfinite(p)}
            | {math.floor(p) + 1 for p in upper if math.isfinite(p)}
        )
    )


def _enc_per_joint_unit(axes: Axes) -> tuple[float, float, float, float]:
    """Shaft encoder pulses per mm (x) or per degree (y, z, w)."""
    n = ENCODER_PULSES_PER_REV
    return (
        n / axes.x.lead_mm_per_rev,
        n * axes.y.reducer_ratio / 360.0,
        n * axes.z.reducer_ratio / 360.0,
        n * axes.w.reducer_ratio / 360.0,
    )


_STATES = {
    (dog, lo, hi): SwitchStates(dog=dog, limit_min=lo, limit_max=hi)
    for dog in (False, True)
    for lo in (False, True)
    for hi in (False, True)
}


def rotary_deg(shaft_enc: int, axis: RotaryAxis) -> float:
    """A rotary joint's angle in degrees: motor revolutions / reducer ratio × 360."""
    return shaft_enc / ENCODER_PULSES_PER_REV / axis.reducer_ratio * 360.0


def joint_to_enc_linear(x_mm: float, axis: LinearAxis) -> int:
    """Shaft position (encoder pulses, rounded) that puts the x joint at x_mm."""
    return round(x_mm / axis.lead_mm_per_rev * ENCODER_PULSES_PER_REV)


def joint_to_enc_rotary(angle_rad: float, axis: RotaryAxis) -> int:
    """Shaft position (encoder pulses, rounded) that puts a rotary joint at angle_rad."""
    return round(angle_rad / (2.0 * math.pi) * axis.reducer_ratio * ENCODER_PULSES_PER_REV)
