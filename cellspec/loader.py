"""Load and validate a cell description (TOML) into `cellspec.description.CellDescription`.

Every check goes through `cellspec.table.Table`, so every message has the same shape:
``file:section.key: value V breaks the rule: R``. To add a section: write a dataclass, a
``_read_<section>(table)`` function that reads it with `Table` and calls ``table.finish()``,
add a field to `CellDescription` and one line to `_build`.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from cellspec.description import (
    DEFAULT_CELL_RESOURCE,
    KINEMATIC_ANGLE_LIMIT_DEG,
    Axes,
    CellDescription,
    Geometry,
    LinearAxis,
    Motion,
    PalletPattern,
    PathHeights,
    PulsePoint,
    RotaryAxis,
    Teach,
)
from cellspec.errors import ConfigError
from cellspec.hardware import (
    FX3U_FREQ_MAX_HZ,
    FX3U_FREQ_MIN_HZ,
    FX3U_POSITION_LIMIT_PLS,
    MRJ4_PA05_MAX,
    MRJ4_PA05_MIN,
)
from cellspec.table import Table

DEFAULT_SOURCE = f"<default {DEFAULT_CELL_RESOURCE}>"


def _read_geometry(t: Table) -> Geometry:
    g = Geometry(
        r_mm=t.float("r_mm", gt=0.0),
        rx_mm=t.float("rx_mm"),
        rz_mm=t.float("rz_mm"),
        rxy_mm=t.float("rxy_mm", gt=0.0),
    )
    t.finish()
    return g


def _read_linear(t: Table) -> LinearAxis:
    ax = LinearAxis(
        lead_mm_per_rev=t.float("lead_mm_per_rev", gt=0.0),
        pulses_per_rev=t.int("pulses_per_rev", ge=MRJ4_PA05_MIN, le=MRJ4_PA05_MAX),
        travel_min_mm=t.float("travel_min_mm"),
        travel_max_mm=t.float("travel_max_mm"),
    )
    t.rule(
        "travel_max_mm",
        ax.travel_max_mm,
        ax.travel_max_mm > ax.travel_min_mm,
        f"must be > travel_min_mm ({ax.travel_min_mm})",
    )
    t.finish()
    return ax


def _read_rotary(t: Table, *, limit_deg: float) -> RotaryAxis:
    ax = RotaryAxis(
        reducer_ratio=t.float("reducer_ratio", gt=0.0),
        pulses_per_rev=t.int("pulses_per_rev", ge=MRJ4_PA05_MIN, le=MRJ4_PA05_MAX),
        travel_min_deg=t.float("travel_min_deg", ge=-limit_deg, le=limit_deg),
        travel_max_deg=t.float("travel_max_deg", ge=-limit_deg, le=limit_deg),
    )
    t.rule(
        "travel_max_deg",
        ax.travel_max_deg,
        ax.travel_max_deg > ax.travel_min_deg,
        f"must be > travel_min_deg ({ax.travel_min_deg})",
    )
    t.finish()
    return ax


def _read_axes(t: Table, geometry: Geometry) -> Axes:
    x = _read_linear(t.table("x"))
    # ρ = x_dis + R_x + R·cos θ1 + R_xy is the waist-to-tool distance; cos θ1 ≥ 0 in the
    # kinematic range, so ρ > 0 everywhere iff it holds at x's rear end with θ1 = ±90°.
    t.rule(
        "x.travel_min_mm",
        x.travel_min_mm,
        x.travel_min_mm + geometry.rx_mm + geometry.rxy_mm > 0.0,
        f"must be > −(rx_mm + rxy_mm) = {-(geometry.rx_mm + geometry.rxy_mm)} so the tool "
        "never reaches the waist axis",
    )
    # y and z are limited to the range where eqs. 4 and 7 invert eqs. 10-16; the wrist is not
    # in the kinematics, it only has to follow −θ2 (checked per point by the HMI).
    axes = Axes(
        x=x,
        y=_read_rotary(t.table("y"), limit_deg=KINEMATIC_ANGLE_LIMIT_DEG),
        z=_read_rotary(t.table("z"), limit_deg=KINEMATIC_ANGLE_LIMIT_DEG),
        w=_read_rotary(t.table("w"), limit_deg=360.0),
    )
    t.finish()
    return axes


def _read_pulse_point(t: Table) -> PulsePoint:
    lim = FX3U_POSITION_LIMIT_PLS
    p = PulsePoint(
        x_pls=t.int("x_pls", ge=-lim, le=lim),
        y_pls=t.int("y_pls", ge=-lim, le=lim),
        z_pls=t.int("z_pls", ge=-lim, le=lim),
    )
    t.finish()
    return p


def _check_in_travel(t: Table, key: str, point: PulsePoint, axes: Axes) -> None:
    """A taught point was read off the axes, so it lies within every axis's travel."""
    x_mm = point.x_pls / axes.x.div_pls_per_mm
    y_deg = math.degrees(point.y_pls / axes.y.div_pls_per_rad)
    z_deg = math.degrees(point.z_pls / axes.z.div_pls_per_rad)
    w_deg = -y_deg  # the wrist follows the waist the other way
    checks = (
        ("x_pls", point.x_pls, x_mm, axes.x.travel_min_mm, axes.x.travel_max_mm, "mm"),
        ("y_pls", point.y_pls, y_deg, axes.y.travel_min_deg, axes.y.travel_max_deg, "°"),
        ("z_pls", point.z_pls, z_deg, axes.z.travel_min_deg, axes.z.travel_max_deg, "°"),
        ("y_pls", point.y_pls, w_deg, axes.w.travel_min_deg, axes.w.travel_max_deg, "° (w)"),
    )
    for name, value, pos, lo, hi, unit in checks:
        t.rule(
            f"{key}.{name}",
            value,
            lo - 1e-9 <= pos <= hi + 1e-9,
            f"gives {pos:.6g}{unit}, outside the axis travel [{lo}, {hi}]{unit}",
        )


def _read_teach(t: Table, axes: Axes) -> Teach:
    teach = Teach(
        start=_read_pulse_point(t.table("start")),
        pick=_read_pulse_point(t.table("pick")),
        place_first=_read_pulse_point(t.table("place_first")),
    )
    for key in ("start", "pick", "place_first"):
        _check_in_travel(t, key, getattr(teach, key), axes)
    t.finish()
    return teach


def _read_pallet(t: Table) -> PalletPattern:
    p = PalletPattern(
        rows=t.int("rows", ge=1, le=100),
        columns=t.int("columns", ge=1, le=100),
        layers=t.int("layers", ge=1, le=100),
        lx_mm=t.float("lx_mm", gt=0.0),
        ly_mm=t.float("ly_mm", gt=0.0),
        lz_mm=t.float("lz_mm", gt=0.0),
    )
    t.finish()
    return p


def _read_path(t: Table) -> PathHeights:
    p = PathHeights(
        p1_z_mm=t.float("p1_z_mm"),
        q1_z_mm=t.float("q1_z_mm"),
        q1_clearance_mm=t.float("q1_clearance_mm", gt=0.0),
    )
    t.finish()
    return p


def _read_motion(t: Table) -> Motion:
    m = Motion(
        f_max_hz=t.int("f_max_hz", ge=FX3U_FREQ_MIN_HZ, le=FX3U_FREQ_MAX_HZ),
        f_min_hz=t.int("f_min_hz", ge=FX3U_FREQ_MIN_HZ, le=FX3U_FREQ_MAX_HZ),
    )
    t.rule("f_min_hz", m.f_min_hz, m.f_min_hz <= m.f_max_hz, f"must be ≤ f_max_hz ({m.f_max_hz})")
    t.finish()
    return m


# The emulator's own sections: passed through unread here (emulator.cell.config reads and
# validates them when a Cell is built), so that the HMI side never loads a device model.
EMULATOR_SECTIONS = ("plc", "io", "drives", "switches", "start", "gripper")
# Bound on an input file (a cell file is ~4 KiB, the shipped program ~11 KiB): /dev/zero or a
# wrong file is refused, not read.
MAX_INPUT_BYTES = 1 << 20


def _build(root: Table, source: str) -> CellDescription:
    sections = {name: root.table(name).raw() for name in EMULATOR_SECTIONS if root.has(name)}
    geometry = _read_geometry(root.table("geometry"))
    axes = _read_axes(root.table("axes"), geometry)
    cell = CellDescription(
        geometry=geometry,
        axes=axes,
        teach=_read_teach(root.table("teach"), axes),
        pallet=_read_pallet(root.table("pallet")),
        path=_read_path(root.table("path")),
        motion=_read_motion(root.table("motion")),
        source=source,
        emulator_sections=sections,
        document=root.raw(),
    )
    root.finish(also_allowed=EMULATOR_SECTIONS)
    return cell


def _parse(text: str, file: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", file=file) from exc


def _default_text() -> str:
    ref = resources.files("cellspec").joinpath("data", DEFAULT_CELL_RESOURCE)
    return ref.read_text(encoding="utf-8")


def layered(base: Mapping[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
    """`changes` over `base`: tables merge key by key (recursively), any other value replaces."""
    out = dict(base)
    for key, value in changes.items():
        old = out.get(key)
        if isinstance(old, Mapping) and isinstance(value, Mapping):
            out[key] = layered(old, value)
        else:
            out[key] = value
    return out


def loads_cell(
    text: str, *, file: str = "<string>", over_defaults: bool = False
) -> CellDescription:
    """Parse and validate a cell description from TOML text; `file` names it in errors.

    With `over_defaults` the text may hold only the keys it changes: it is layered over the
    shipped `cellspec/data/cell.toml` (see `layered`) before validation."""
    data = _parse(text, file)
    if over_defaults:
        data = layered(_parse(_default_text(), DEFAULT_SOURCE), data)
    return _build(Table(data, file=file, prefix=""), file)


def read_text_file(path: str | Path, *, what: str, limit_bytes: int = MAX_INPUT_BYTES) -> str:
    """A UTF-8 text file of at most `limit_bytes` (an input of the project: a cell file, a PLC
    program, a scenario); ConfigError naming the file and `what` otherwise."""
    file = str(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(limit_bytes + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read the {what}: {exc.strerror}", file=file) from exc
    if len(raw) > limit_bytes:
        raise ConfigError(f"the {what} is larger than {limit_bytes} bytes", file=file)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"the {what} is not UTF-8 text: {exc}", file=file) from exc


def load_cell(path: str | Path | None = None) -> CellDescription:
    """Load a cell file layered over the shipped defaults (it may hold only the keys it
    changes); None loads the packaged default `cellspec/data/cell.toml` alone."""
    if path is None:
        return loads_cell(_default_text(), file=DEFAULT_SOURCE)
    text = read_text_file(path, what="cell description")
    return loads_cell(text, file=str(path), over_defaults=True)


def to_toml(document: Mapping[str, Any]) -> str:
    """A cell document (as `CellDescription.document`) as TOML text, for --print-config."""
    return tomli_w.dumps(document)
