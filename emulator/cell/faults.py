"""Faults on the cabinet's wires that belong to no device: pulses lost on a pulse line.

Noise or a loose contact on a pulse line makes the drive miss pulses the PLC sent: the PLC's
current value says the axis arrived, the drive follows only what it counted, so the encoder
stands short of the target by the pulses lost (and INP is ON: the drive's own droop is 0).
The cell passes its five pulse lines through `LineFaults.apply` only while a loss is pending.
A fault is a condition set from outside, not cell state: `Cell.snapshot()` does not carry it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cellspec.errors import StateError
from emulator.signals import LineSignal

LINE_AXES = ("x", "y", "z", "w")
AxisLines = tuple[
    tuple[LineSignal, LineSignal],
    tuple[LineSignal, LineSignal],
    tuple[LineSignal, LineSignal],
    tuple[LineSignal, LineSignal],
]


@dataclass(slots=True)
class LineFaults:
    """Pulses still to be lost per axis (x, y, z: the PP line from their Y000-Y002 output; w: the
    1PG's FP then RP lines), and how many each axis has lost so far."""

    pending_pls: dict[str, int] = field(default_factory=dict)
    lost_pls: dict[str, int] = field(default_factory=lambda: dict.fromkeys(LINE_AXES, 0))

    def lose(self, axis: str, pulses: int) -> None:
        """Drop the next `pulses` pulses on `axis`'s line (added to any still pending)."""
        if axis not in LINE_AXES:
            raise StateError(f"pulse line {axis!r}: no such axis ({', '.join(LINE_AXES)})")
        if isinstance(pulses, bool) or not isinstance(pulses, int) or pulses < 1:
            raise StateError(f"pulse line {axis}: pulses={pulses!r} must be a whole number ≥ 1")
        self.pending_pls[axis] = self.pending_pls.get(axis, 0) + pulses

    def _take(self, axis: str, line: LineSignal) -> LineSignal:
        n = self.pending_pls.get(axis, 0)
        if not n or not line.pulses:
            return line
        k = min(n, line.pulses)
        self.lost_pls[axis] += k
        if k == n:
            del self.pending_pls[axis]
        else:
            self.pending_pls[axis] = n - k
        return LineSignal(line.pulses - k, line.level, line.zero_stop)

    def take(self, axis: str, pp: LineSignal, np: LineSignal) -> tuple[LineSignal, LineSignal]:
        """One axis's two lines over an interval less the lost pulses: x, y, z lose them on
        PP (NP is their sign line), w on the 1PG's FP, then RP."""
        if axis == "w":
            return self._take("w", pp), self._take("w", np)
        return self._take(axis, pp), np

    def apply(self, lines: AxisLines) -> AxisLines:
        """One interval's pulse lines per axis (x, y, z: (PP, NP); w: (FP, RP)) less the lost
        pulses."""
        (ppx, npx), (ppy, npy), (ppz, npz), (fp, rp) = lines
        return (
            self.take("x", ppx, npx),
            self.take("y", ppy, npy),
            self.take("z", ppz, npz),
            self.take("w", fp, rp),
        )
