"""Linked motion (paper section 3.2, eqs. 17-18): all moving axes start and arrive together.

    t = max_i |Δi_pls| / f_max            (eq. 17; here over x, y, z and the wrist w)
    f_i = |Δi_pls| / t                    (eq. 18)

The FX3U takes whole Hz in 10..100,000 (DDRVA, docs/hardware.md#positioning-instructions tag R), so
each f_i is rounded to
the whole Hz (floor or ceiling) whose arrival time |Δi|/f_i is nearer t, then held at ≥ f_min;
the leading axis runs at exactly f_max. What rounding leaves is reported as the arrival
spread (latest − earliest arrival of the moving axes). An axis that does not move gets no
move at all (frequency 0, no DDRVA). Acceleration ramps (D8348/D8349) are not modelled here:
like the paper, this assumes each axis runs at its own constant frequency.

The paper's eq. 17 takes the max over x, y, z only; the wrist is included here so that its
frequency can never exceed f_max.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cellspec.errors import ParameterError, UnreachableError
from cellspec.hardware import FX3U_FREQ_MAX_HZ, FX3U_FREQ_MIN_HZ, FX3U_POSITION_LIMIT_PLS

AXIS_NAMES = ("x", "y", "z", "w")
Pulses4 = tuple[int, int, int, int]


@dataclass(frozen=True, slots=True)
class AxisMove:
    """One axis's absolute move: DDRVA target `target_pls` at `freq_hz`."""

    axis: str
    start_pls: int
    target_pls: int
    freq_hz: int

    @property
    def delta_pls(self) -> int:
        return self.target_pls - self.start_pls

    @property
    def time_s(self) -> float:
        """Arrival time at constant frequency."""
        return abs(self.delta_pls) / self.freq_hz


@dataclass(frozen=True, slots=True)
class LinkedMove:
    """A linked move of the four axes; `moves` holds only the axes that move."""

    start_pls: Pulses4
    target_pls: Pulses4
    moves: tuple[AxisMove, ...]
    ideal_time_s: float  # eq. 17's t
    f_max_hz: int

    @property
    def duration_s(self) -> float:
        """When the last axis arrives."""
        return max((m.time_s for m in self.moves), default=0.0)

    @property
    def spread_s(self) -> float:
        """Latest minus earliest arrival among the moving axes (0 if fewer than two move)."""
        times = [m.time_s for m in self.moves]
        return max(times) - min(times) if len(times) > 1 else 0.0

    def freq_hz(self, axis: str) -> int:
        """The axis's frequency, 0 if it does not move."""
        if axis not in AXIS_NAMES:
            raise ParameterError(f"no axis {axis!r}; axes are {', '.join(AXIS_NAMES)}")
        return next((m.freq_hz for m in self.moves if m.axis == axis), 0)

    def move(self, axis: str) -> AxisMove | None:
        return next((m for m in self.moves if m.axis == axis), None)


def _check_pulses(name: str, pulses: Pulses4) -> None:
    if len(pulses) != len(AXIS_NAMES):
        raise ParameterError(f"{name} must give 4 pulse coordinates (x, y, z, w), got {pulses!r}")
    for axis, p in zip(AXIS_NAMES, pulses, strict=True):
        if isinstance(p, bool) or not isinstance(p, int):
            raise ParameterError(f"{name} {axis} = {p!r}: pulse coordinates are whole numbers")
        if abs(p) > FX3U_POSITION_LIMIT_PLS:
            raise UnreachableError(
                f"{name} {axis} = {p} pls is beyond the FX3U DDRVA range ±{FX3U_POSITION_LIMIT_PLS}"
            )


def _whole_hz(delta_pls: int, t_s: float, f_min_hz: int, f_max_hz: int) -> int:
    """The whole frequency in [f_min, f_max] whose arrival time is nearest t (eq. 18)."""
    exact = delta_pls / t_s
    candidates = {min(max(f, f_min_hz), f_max_hz) for f in (math.floor(exact), math.ceil(exact))}
    return min(candidates, key=lambda f: (abs(delta_pls / f - t_s), -f))


def link(
    start_pls: Pulses4,
    target_pls: Pulses4,
    f_max_hz: int = FX3U_FREQ_MAX_HZ,
    f_min_hz: int = FX3U_FREQ_MIN_HZ,
) -> LinkedMove:
    """Eqs. 17-18 for one move of the four axes (x, y, z, w) from `start_pls` to `target_pls`."""
    for name, value in (("f_max_hz", f_max_hz), ("f_min_hz", f_min_hz)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"{name} = {value!r}: must be a whole number of Hz")
        if not FX3U_FREQ_MIN_HZ <= value <= FX3U_FREQ_MAX_HZ:
            raise ParameterError(
                f"{name} = {value}: must be in the FX3U range "
                f"{FX3U_FREQ_MIN_HZ}..{FX3U_FREQ_MAX_HZ} Hz"
            )
    if f_min_hz > f_max_hz:
        raise ParameterError(f"f_min_hz = {f_min_hz} must be ≤ f_max_hz = {f_max_hz}")
    _check_pulses("start", start_pls)
    _check_pulses("target", target_pls)
    deltas = [t - s for s, t in zip(start_pls, target_pls, strict=True)]
    lead = max(abs(d) for d in deltas)
    t_s = lead / f_max_hz  # eq. 17
    moves = tuple(
        AxisMove(axis, s, e, _whole_hz(abs(d), t_s, f_min_hz, f_max_hz))  # eq. 18
        for axis, s, e, d in zip(AXIS_NAMES, start_pls, target_pls, deltas, strict=True)
        if d != 0
    )
    return LinkedMove(
        start_pls=(start_pls[0], start_pls[1], start_pls[2], start_pls[3]),
        target_pls=(target_pls[0], target_pls[1], target_pls[2], target_pls[3]),
        moves=moves,
        ideal_time_s=t_s,
        f_max_hz=f_max_hz,
    )
