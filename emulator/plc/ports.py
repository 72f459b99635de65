"""The CPU's ports to the devices it drives: the built-in positioning (Y0-Y2) and special units.

The interpreter knows no pulse timing and no buffer-memory layout: it resolves a positioning
instruction's operands and hands them to a `PositioningPort` each scan, and sends FROM/TO to a
`SpecialUnit` by unit number. Keeping these as small protocols lets each side be tested alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from cellspec.devices import DeviceRef


@dataclass(frozen=True, slots=True)
class PositioningRequest:
    """A positioning instruction's operands, resolved to values in the scan it executes.

    instruction: "PLSY" | "DPLSY" | "DRVI" | "DDRVI" | "DRVA" | "DDRVA" | "DSZR" | "PLSV" | "DPLSV"
    channel: 0, 1, 2 for Y000, Y001, Y002
    frequency_hz: PLSY/DRVI/DRVA operating frequency; PLSV signed speed (sign = direction)
    pulses: PLSY pulse count (0 = run until stopped), DRVI relative amount, DRVA absolute target
    dog, zero: DSZR's near-point (DOG) and zero-phase input devices
    """

    instruction: str
    channel: int
    frequency_hz: int = 0
    pulses: int = 0
    dog: DeviceRef | None = None
    zero: DeviceRef | None = None


@dataclass(frozen=True, slots=True)
class PositioningResult:
    """What the CPU writes back after the instruction: M8029 (complete), M8329 (abnormal end),
    and the direction operand (True = forward / increasing current value; None = leave it)."""

    complete: bool = False
    abnormal: bool = False
    direction: bool | None = None


class PositioningPort(Protocol):
    def execute(self, key: int, request: PositioningRequest, energized: bool) -> PositioningResult:
        """Called every scan for every positioning instruction in program order, except as
        below. `key` is the instruction's identity in the program (stable across scans);
        `energized` its drive contact. A rising `energized` starts the instruction (if its
        channel is free); staying ON keeps it; falling OFF decelerates it to a stop.

        The rule every port keeps: a call that is not energized, for a key whose previous call
        was not energized either, returns `PositioningResult()` (nothing complete, nothing
        abnormal, direction left) and changes nothing. So the CPU skips such calls: it keeps
        one bit per instruction in its scan state (`ScanState.positioning_idle`, set after
        each call, cleared at STOP->RUN, power off and program load, saved and restored with
        the CPU's snapshot) and writes M8029 = M8329 = 0 itself. A port's state and the CPU's
        must therefore be restored from the same instant, as `Cell.restore` does."""
        ...


class SpecialUnit(Protocol):
    """A special function unit reached by FROM/TO (e.g. the FX2N-1PG), 16-bit BFM words."""

    def read_bfm(self, index: int) -> int: ...

    def write_bfm(self, index: int, value: int) -> None: ...
