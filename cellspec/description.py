"""The cell description: one TOML file describes the robot, its transmissions and the job.

Both sides read it: the HMI for the paper's kinematics (geometry, divs, taught points, pallet
pattern), the emulator for the mechanics it models. The dataclasses here are the contract;
`load_cell()` builds them from a file and validates every key (unknown keys are errors).

Derived quantities (x_div, y_div, z_div, w_div, the wrist ratio) are properties, never stored,
so they cannot disagree with the transmission they come from.

The loader is `cellspec.loader` (`load_cell`, `loads_cell`); the emulator's own sections
([plc], [io], [drives], [switches], [start], [gripper]) are read by `emulator.cell.config`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

# eq. 4 (asin) gives |θ1| ≤ 90° and eq. 7 (atan, with x_d + R_xy > 0) gives |θ2| < 90°:
# outside these the paper's two-plane solution is not the inverse of its own eqs. 10-16.
KINEMATIC_ANGLE_LIMIT_DEG = 90.0

DEFAULT_CELL_RESOURCE = "cell.toml"


@dataclass(frozen=True, slots=True)
class Geometry:
    """Paper section 2: R (small-arm radius), R_x, R_z (offsets from the calculation point B'
    to the tool point D) and R_xy (origin O to the waist axis O_y), all in mm."""

    r_mm: float
    rx_mm: float
    rz_mm: float
    rxy_mm: float


@dataclass(frozen=True, slots=True)
class LinearAxis:
    """The x axis: a lead screw. `pulses_per_rev` is the drive's command pulses per motor
    revolution (MR-J4 PA05, or the electronic gear)."""

    lead_mm_per_rev: float
    pulses_per_rev: int
    travel_min_mm: float
    travel_max_mm: float

    @property
    def div_pls_per_mm(self) -> float:
        """x_div of eq. 9."""
        return self.pulses_per_rev / self.lead_mm_per_rev


@dataclass(frozen=True, slots=True)
class RotaryAxis:
    """A rotary axis (y waist, z small arm, w wrist): a reducer of `reducer_ratio` motor
    revolutions per joint revolution."""

    reducer_ratio: float
    pulses_per_rev: int
    travel_min_deg: float
    travel_max_deg: float

    @property
    def div_pls_per_rad(self) -> float:
        """y_div / z_div of eq. 9 (and the wrist's w_div)."""
        return self.pulses_per_rev * self.reducer_ratio / (2.0 * math.pi)


@dataclass(frozen=True, slots=True)
class Axes:
    x: LinearAxis
    y: RotaryAxis
    z: RotaryAxis
    w: RotaryAxis

    @property
    def wrist_ratio(self) -> float:
        """w pulses per y pulse: the wrist turns opposite to the waist by the same angle."""
        return -self.w.div_pls_per_rad / self.y.div_pls_per_rad


@dataclass(frozen=True, slots=True)
class PulsePoint:
    """A taught point as read off the axes: absolute pulse coordinates of x, y, z (the wrist
    w is not taught: it follows the waist, w_pls = −θ2·w_div)."""

    x_pls: int
    y_pls: int
    z_pls: int


@dataclass(frozen=True, slots=True)
class Teach:
    """Paper section 1.2: the taught points, in pulse coordinates."""

    start: PulsePoint  # P
    pick: PulsePoint  # P2
    place_first: PulsePoint  # Q of box #1


@dataclass(frozen=True, slots=True)
class PalletPattern:
    """Eq. 1 generalised: `rows` boxes along y (the fast index, (n−1) % rows), `columns`
    along x, `layers` along z; spacings l_x, l_y, l_z in mm (x and y step down from box #1,
    z steps up)."""

    rows: int
    columns: int
    layers: int
    lx_mm: float
    ly_mm: float
    lz_mm: float

    @property
    def count(self) -> int:
        return self.rows * self.columns * self.layers


@dataclass(frozen=True, slots=True)
class PathHeights:
    """Heights of the intermediate points (paper section 1.1), as z_d in mm.

    P1 is above P2 at `p1_z_mm`; Q1 is above Q at max(`q1_z_mm`, z_Q + `q1_clearance_mm`)
    so that it stays above an upper layer; Q2 is above Q at the start point's height."""

    p1_z_mm: float
    q1_z_mm: float
    q1_clearance_mm: float


@dataclass(frozen=True, slots=True)
class Motion:
    """Linked motion (eqs. 17-18): f_max of eq. 17 and the lowest frequency an axis may be
    given (an axis below it runs at f_min and arrives early)."""

    f_max_hz: int
    f_min_hz: int


@dataclass(frozen=True, slots=True)
class CellDescription:
    """The whole cell. `source` names the file it was read from (for messages).

    `emulator_sections` holds the emulator's own sections ([plc], [io], [drives], [switches],
    [start], [gripper]; all optional) as parsed and not yet validated: the emulator reads them
    (emulator.cell.config) when a Cell is built, so this side never loads a device model.
    `document` is the whole TOML document the description was built from (after layering over
    the defaults), for `--print-config`."""

    geometry: Geometry
    axes: Axes
    teach: Teach
    pallet: PalletPattern
    path: PathHeights
    motion: Motion
    source: str
    emulator_sections: Mapping[str, Any]
    document: Mapping[str, Any]
