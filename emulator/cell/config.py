"""The emulator's sections of the cell description: [plc], [io], [drives], [switches], [start].

All of them are optional: a file written for the HMI alone (geometry, axes, teach, pallet) gets
the defaults below, which are those of docs/cell.md. Every key is validated by
`cellspec.table.Table` (unknown keys are errors).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction

from cellspec.description import Axes, CellDescription
from cellspec.errors import ConfigError, ParameterError
from cellspec.table import Table
from emulator.cell.wiring import IoAssignment, build_io
from emulator.drive.mrj4a import (
    ENCODER_PULSES_PER_REV,
    PA21_INITIAL,
    RENAMED,
    VALIDATORS,
    DriveParams,
    pa21_selects_pa05,
)
from emulator.mechanics.robot import AXES, AxisSwitches, SwitchLayout

DEFAULT_SCAN_PERIOD_US = 1000  # FX3U scan; the paper's cell needs ~1 ms (docs/cell.md)
# MR-J4-A PA13 for the paper's wiring: digit 1 = 1 pulse train + sign, digit 2 = 0 positive
# logic, digit 3 = 1 filter ≤ 1 Mpps (docs/hardware.md#mr-j4-a MR-J4-A, tag R; docs/drive.md).
DEFAULT_PA13 = 0x0101
GRIPPER_CLOSE_TIME_MS = 150  # solenoid gripper, close/open time until the sensor changes (R)

_DRIVE_INT_KEYS = tuple(name.lower() for name in VALIDATORS)  # pa01 ... pc51 (docs/drive.md)
_DRIVE_FLOAT_KEYS = ("kp_rad_s", "max_speed_rpm")
_SWITCH_KEYS = ("dog_min", "dog_max", "limit_min", "limit_max", "hard_min", "hard_max")


@dataclass(frozen=True, slots=True)
class PlcConfig:
    scan_period_us: int = DEFAULT_SCAN_PERIOD_US

    @property
    def scan_period_ns(self) -> int:
        return self.scan_period_us * 1000


@dataclass(frozen=True, slots=True)
class StartPosition:
    """Where the robot stands at power-on (joint units). Homing finds the origin from here."""

    x_mm: float = 420.0
    y_deg: float = 12.0
    z_deg: float = 8.0
    w_deg: float = -7.0


@dataclass(frozen=True, slots=True)
class EmulatorConfig:
    plc: PlcConfig
    io: IoAssignment
    drives: Mapping[str, DriveParams]
    switches: SwitchLayout
    start: StartPosition
    gripper_close_time_ms: int = GRIPPER_CLOSE_TIME_MS


def default_drive(axes: Axes, axis: str) -> DriveParams:
    """The paper's drive setting: pulse train + sign; the gear is the axis's pulses_per_rev as
    PA05, which PA21 selects (digit 4 = 1, its initial value: docs/hardware.md#mr-j4-a PA05)."""
    return DriveParams(
        pa05=getattr(axes, axis).pulses_per_rev, pa21=PA21_INITIAL, pa13=DEFAULT_PA13
    )


# The wrist's half-travel cam ends this many pitches beyond joint 0 (R): the 1PG counts its
# zero-point signal from the DOG's front end (#3 b13 = 0, docs/hardware.md#fx2n-1pg), so the
# first Z phase after the cam's edge, on the way down, is joint 0.
W_DOG_EDGE_PITCH = 0.4


def default_switches(axes: Axes) -> SwitchLayout:
    """The robot's default switch layout, with the wrist's DOG a half-travel cam: the 1PG's
    zero return has no DOG search (docs/hardware.md#fx2n-1pg 1PG, R), so the program needs to
    know which side of the origin the wrist is on; the DOG tells it (ON = the - side, jog + off
    it first). The cam reaches the hard stop, so no position on the - side reads as the + side;
    its edge is W_DOG_EDGE_PITCH beyond joint 0."""
    layout = SwitchLayout.default(axes)
    edge = W_DOG_EDGE_PITCH * 360.0 / axes.w.reducer_ratio
    w = dataclasses.replace(layout.w, dog_min=layout.w.hard_min, dog_max=edge)
    return dataclasses.replace(layout, w=w)


def default_emulator(axes: Axes) -> EmulatorConfig:
    return EmulatorConfig(
        plc=PlcConfig(),
        io=IoAssignment(),
        drives={a: default_drive(axes, a) for a in AXES},
        switches=default_switches(axes),
        start=StartPosition(),
    )


def emulator_config(desc: CellDescription) -> EmulatorConfig:
    """Read and validate the emulator's sections of a cell description (the loader in
    cellspec passes them through unread); errors name the description's file and key."""
    root = Table(desc.emulator_sections, file=desc.source, prefix="")
    return read_emulator_sections(root, desc.axes, file=desc.source)


def read_emulator_sections(root: Table, axes: Axes, *, file: str) -> EmulatorConfig:
    """Read the optional emulator sections from a table holding them."""
    base = default_emulator(axes)
    plc = base.plc
    if root.has("plc"):
        t = root.table("plc")
        if t.has("scan_period_us"):
            plc = PlcConfig(scan_period_us=t.int("scan_period_us", ge=100, le=100_000))
        t.finish()
    io = base.io
    if root.has("io"):
        io = _read_io(root.table("io"), file)
    drives = dict(base.drives)
    if root.has("drives"):
        t = root.table("drives")
        for axis in AXES:
            if t.has(axis):
                sub = t.table(axis)
                drives[axis] = _read_drive(sub, drives[axis])
                _check_gear_matches_axis(sub, drives[axis], getattr(axes, axis).pulses_per_rev)
        t.finish()
    switches = base.switches
    if root.has("switches"):
        switches = _read_switches(root.table("switches"), switches)
    start = base.start
    if root.has("start"):
        start = _read_start(root.table("start"), axes, switches)
    grip = base.gripper_close_time_ms
    if root.has("gripper"):
        t = root.table("gripper")
        if t.has("close_time_ms"):
            grip = t.int("close_time_ms", ge=0, le=10_000)
        t.finish()
    return EmulatorConfig(plc, io, drives, switches, start, grip)


def _read_io(t: Table, file: str) -> IoAssignment:
    given: dict[str, dict[str, str]] = {"inputs": {}, "outputs": {}}
    for part in ("inputs", "outputs"):
        if t.has(part):
            sub = t.table(part)
            raw = sub.raw()
            for name in raw:
                given[part][name] = sub.str(name)
            sub.finish()
    t.finish()
    return build_io(given["inputs"], given["outputs"], file=file)


def _read_drive(t: Table, base: DriveParams) -> DriveParams:
    """One [drives.<axis>] table over `base`: each parameter checked on its own (the error names
    its key), then the set as a whole (the gear ratio ties PA05, PA06, PA07 and PA21)."""
    for old, (new, why) in RENAMED.items():
        if t.has(old.lower()):
            raise t.error(old.lower(), t.raw()[old.lower()], f"renamed {new.lower()}: {why}")
    changes: dict[str, int | float] = {}
    for key in _DRIVE_INT_KEYS:
        if t.has(key):
            value = t.int(key, ge=0)
            try:
                VALIDATORS[key.upper()](value)
            except ParameterError as exc:
                raise t.error(key, value, str(exc)) from exc
            changes[key] = value
    for key in _DRIVE_FLOAT_KEYS:
        if t.has(key):
            changes[key] = t.float(key, gt=0.0)
    if t.has("max_input_pps"):
        changes["max_input_pps"] = t.int("max_input_pps", ge=1)
    t.finish()
    try:
        return dataclasses.replace(base, **changes)  # type: ignore[arg-type]
    except ParameterError as exc:  # each value is valid alone: the gear ratio PA06/PA07 is not
        key = next((k for k in ("pa06", "pa07", "pa21") if k in changes), "")
        raise t.error(key, changes.get(key), str(exc)) from exc


def _check_gear_matches_axis(t: Table, params: DriveParams, pulses_per_rev: int) -> None:
    """The drive's gear must turn the motor once per `pulses_per_rev` command pulses, the
    axis's value the HMI plans with (encoder pulses per rev × CDV / CMX, exactly)."""
    cmx, cdv = params.gear()
    if pulses_per_rev * cmx == ENCODER_PULSES_PER_REV * cdv:
        return
    per_rev = Fraction(ENCODER_PULSES_PER_REV * cdv, cmx)
    per_rev_text = str(per_rev) if per_rev.denominator == 1 else f"{float(per_rev):.10g}"
    if pa21_selects_pa05(params.pa21):
        key, value, how = "pa05", params.pa05, f"PA05 = {pulses_per_rev}"
    else:
        key, value = "pa06", params.pa06
        gear = Fraction(ENCODER_PULSES_PER_REV, pulses_per_rev)
        how = f"PA06/PA07 = {gear.numerator}/{gear.denominator} or PA21 digit 4 = 1 with PA05"
    raise t.error(
        key,
        value,
        f"the drive turns the motor once per {per_rev_text} command pulses but the axis's "
        f"pulses_per_rev is {pulses_per_rev} (the HMI plans with it): set {how}",
    )


def _read_switches(t: Table, base: SwitchLayout) -> SwitchLayout:
    per_axis: dict[str, AxisSwitches] = {}
    for axis in AXES:
        current: AxisSwitches = getattr(base, axis)
        if t.has(axis):
            sub = t.table(axis)
            changes = {k: sub.float(k) for k in _SWITCH_KEYS if sub.has(k)}
            sub.finish()
            current = dataclasses.replace(current, **changes)
            try:
                current.validate(axis)
            except ConfigError as exc:
                raise sub.error("", changes, str(exc)) from exc
        per_axis[axis] = current
    t.finish()
    return SwitchLayout(**per_axis)


def _read_start(t: Table, axes: Axes, switches: SwitchLayout) -> StartPosition:
    base = StartPosition()
    values = {}
    for key, axis in (("x_mm", "x"), ("y_deg", "y"), ("z_deg", "z"), ("w_deg", "w")):
        if not t.has(key):
            values[key] = getattr(base, key)
            continue
        s: AxisSwitches = getattr(switches, axis)
        v = t.float(key)
        t.rule(
            key,
            v,
            s.hard_min < v < s.hard_max,  # (t.float refuses non-finite values)
            f"must lie between the hard stops ({s.hard_min}, {s.hard_max})",
        )
        values[key] = v
    t.finish()
    return StartPosition(**values)
