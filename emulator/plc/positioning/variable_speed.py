"""PLSV / DPLSV (FNC157) variable-speed pulse output: steering one channel toward a signed speed.

docs/hardware.md#positioning-instructions lists PLSV as "variable-speed output (R)"; the rules here
are this project choices (docs/positioning.md "PLSV / DPLSV"):
- the speed operand is re-read every scan while the drive contact is ON; its sign is the
  direction (positive = current value up), |speed| 0..100,000 Hz, 0 = stop and stay active;
- with M8338 OFF at the start (the default) there is no ramp: a new speed holds from the next
  interval on; with M8338 ON the channel ramps with the D8342-D8349 slopes (bias, max, accel,
  decel times, as the other instructions) and the speed is clamped to D8343;
- a sign change stops first (decelerating when ramps apply), then leaves one interval with no
  pulses so the program can copy the new direction operand to its direction output, then runs
  the other way (the same pause as DSZR's reversals);
- a limit flag (M8343 forward, M8344 reverse) in the direction of travel stops the output
  (with the decel slope when ramps apply) and ends the instruction abnormally (M8329); a start
  toward a limit that is ON is refused the same way, with no pulses.

`step_variable_speed` runs once per scan at the start of the channel's `advance`, as the DSZR
sequence does; the caller owns the channel's direction and the current value.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from emulator.plc.devices import DeviceMemory
from emulator.plc.positioning.devices import (
    M_FORWARD_LIMIT,
    M_PLSV_RAMP,
    M_REVERSE_LIMIT,
    PLSV_MAX_SPEED_HZ,
    m_block,
    read_ramp,
)
from emulator.profile import PulseProfile, Ramp


@dataclass(slots=True)
class VariableSpeed:
    """One PLSV's progress.

    target_hz: the latest speed operand, signed (the sign is the direction).
    applied_hz: the |speed| the profile was last told to reach in the present direction;
      0 while stopping or stopped.
    failed: a limit ended the instruction (abnormal end).
    """

    target_hz: int
    applied_hz: int = 0
    failed: bool = False

    def snapshot(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_snapshot(cls, snap: dict[str, Any]) -> VariableSpeed:
        return cls(int(snap["target_hz"]), int(snap["applied_hz"]), bool(snap["failed"]))


def variable_speed_start(
    memory: DeviceMemory, channel: int, speed_hz: int
) -> tuple[bool, Ramp | None]:
    """Whether a PLSV / DPLSV may start at `speed_hz`, and its ramp (None: M8338 OFF, no ramp).
    Refused (an abnormal end, no pulses): |speed| out of range, D8342-D8349 out of range with
    M8338 ON, or a start toward a limit that is ON."""
    if abs(speed_hz) > PLSV_MAX_SPEED_HZ:
        return False, None
    ramp = None
    if memory.m[M_PLSV_RAMP]:  # M8338 sampled at the start only (R)
        ramp = read_ramp(memory, channel)
        if ramp is None:
            return False, None
    limit = M_FORWARD_LIMIT if speed_hz > 0 else M_REVERSE_LIMIT
    if speed_hz != 0 and memory.m[m_block(channel) + limit]:
        return False, None  # R: no start toward a limit that is already ON
    return True, ramp


def step_variable_speed(
    vs: VariableSpeed,
    profile: PulseProfile,
    ramp: Ramp | None,
    direction: bool | None,
    memory: DeviceMemory,
    mb: int,
) -> bool | None:
    """Once per scan, before the interval's pulses. `direction` is the channel's present
    direction (None: none reported yet). Returns a new direction to report, or None; when it
    returns one, this interval carries no pulses (the program copies the direction first)."""
    m = memory.m
    target = vs.target_hz
    speed_hz = abs(target)
    want_forward = target > 0
    if profile.busy:
        if m[mb + (M_FORWARD_LIMIT if direction else M_REVERSE_LIMIT)]:
            profile.decelerate_stop(ramp)  # limit in the direction of travel: stop, M8329
            vs.failed = True
            return None
        if target != 0 and want_forward == direction:
            if speed_hz != vs.applied_hz:
                profile.change_speed(speed_hz, ramp)  # ramp None: the new speed at once
                vs.applied_hz = speed_hz
            return None
        if vs.applied_hz != 0:  # speed 0 or a sign change: stop (at once without ramps)
            profile.decelerate_stop(ramp)
            vs.applied_hz = 0
        if profile.busy:
            return None
    if target == 0:
        return None
    if m[mb + (M_FORWARD_LIMIT if want_forward else M_REVERSE_LIMIT)]:
        vs.failed = True  # toward a limit that is ON: abnormal end, no pulses
        return None
    if want_forward != direction:
        return want_forward  # stopped: turn now, start on the next interval
    profile.start_run(speed_hz, ramp)  # from the bias speed when ramps apply
    vs.applied_hz = speed_hz
    return None
