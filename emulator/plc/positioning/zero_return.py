"""DSZR (FNC150) zero return with DOG search: the sequence of speeds and reversals.

docs/hardware.md#positioning-instructions (DSZR row, R), the paper's section 3 (origin return):
  (A) in front of the DOG: zero-return speed toward the origin; the DOG's front end
      (OFF -> ON): decelerate to creep; the DOG's rear end (ON -> OFF): zero signals count from
      here; the first zero-signal rising edge: stop (no ramp), current value cleared. So the
      axis stops outside its DOG, at the first Z phase past the rear end (Mitsubishi advises the
      rear end about half a motor revolution before that Z phase: docs/drive.md "Switch
      placement"). A rear end met before creep is reached arms the zero signal all the same (R);
  (B) DOG already ON at start: DOG search (R): zero-return speed away from the origin until
      the DOG turns OFF, decelerate, reverse, then a normal return as (A);
  (C) beyond the DOG (or standing on the origin-side limit): zero-return speed toward the
      origin until the origin-side limit (M8344 for a negative return) turns ON, decelerate,
      reverse, zero-return speed away from the origin until the DOG has turned ON and OFF
      again, decelerate, reverse, then a normal return as (A).
  Abnormal end (M8329): both limits met; the origin-side limit while on the DOG or armed; the
  origin-side limit again on the normal return after a search (the DOG was not met).

This is the one place of the rule: `PulseOutputs` calls `start_zero_return` and
`step_zero_return`. The DOG and zero inputs are sampled once per scan (the X image), at the
start of the next `advance`; while ARMED, a zero signal wired as an interrupt input also stops
the pulses inside the interval, at the drive's Z phase (`PulseOutputs.wire_zero_signal`, the
line's zero_stop), and its edge in the X image then ends the instruction. A reversal waits one
interval with no pulses so the program can copy the new direction operand to its direction
output before the first pulse of the new direction.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import Enum
from typing import Any

from cellspec.devices import to_s16
from cellspec.errors import StateError
from emulator.plc.devices import DeviceMemory
from emulator.plc.ports import PositioningRequest
from emulator.plc.positioning.devices import (
    D_CREEP,
    D_ZERO_RETURN,
    M_DOG_REVERSE,
    M_FORWARD_LIMIT,
    M_REVERSE_LIMIT,
    M_ZERO_RETURN_FORWARD,
    M_ZERO_REVERSE,
    MAX_FREQ_HZ,
    MIN_FREQ_HZ,
    d_block,
)
from emulator.profile import PulseProfile, Ramp


class Phase(Enum):
    FAST = "fast"  # toward the origin at zero-return speed, looking for the DOG's front end
    DOG = "dog"  # DOG front end seen: to creep (decelerating, then at creep) until its rear end
    ARMED = "armed"  # DOG rear end passed: the first zero-signal edge stops
    STOP_ESCAPE = "stop_escape"  # origin-side limit hit: stopping before reversing
    ESCAPE_START = "escape_start"  # reversed; starts away from the origin next interval
    ESCAPE = "escape"  # away from the origin at zero-return speed until the DOG is passed
    STOP_RETURN = "stop_return"  # DOG passed: stopping before the normal return
    RETURN_START = "return_start"  # reversed; the normal return (FAST) starts next interval
    DONE = "done"  # zero signal: stopped, current value cleared
    FAILED = "failed"  # abnormal end (both limits, a limit on the DOG, no DOG after a search)


@dataclass(slots=True)
class ZeroReturn:
    """One DSZR's progress. home_forward: the return runs toward increasing current value."""

    dog_table: str
    dog_index: int
    zero_table: str
    zero_index: int
    fast_hz: int
    creep_hz: int
    phase: Phase = Phase.FAST
    home_forward: bool = False
    dog_prev: bool = False
    zero_prev: bool = False
    seen_dog: bool = False
    searched: bool = False  # a DOG search ran: the origin-side limit again is an abnormal end
    _dog_bits: bytearray | None = field(default=None, repr=False, compare=False)
    _zero_bits: bytearray | None = field(default=None, repr=False, compare=False)

    def inputs(self, memory: DeviceMemory, mb: int) -> tuple[bool, bool]:
        """(DOG, zero) after the logic-reverse flags M8345/M8346."""
        if self._dog_bits is None or self._zero_bits is None:
            self._dog_bits = memory.bit_table(self.dog_table)
            self._zero_bits = memory.bit_table(self.zero_table)
        m = memory.m
        dog = bool(self._dog_bits[self.dog_index]) != bool(m[mb + M_DOG_REVERSE])
        zero = bool(self._zero_bits[self.zero_index]) != bool(m[mb + M_ZERO_REVERSE])
        return dog, zero

    def snapshot(self) -> dict[str, Any]:
        snap = asdict(self)
        del snap["_dog_bits"], snap["_zero_bits"]
        snap["phase"] = self.phase.value
        return snap

    @classmethod
    def from_snapshot(cls, snap: dict[str, Any]) -> ZeroReturn:
        fields = dict(snap)
        fields["phase"] = Phase(fields["phase"])
        return cls(**fields)


def zero_return_setup(memory: DeviceMemory, req: PositioningRequest) -> ZeroReturn | None:
    """A DSZR's state from its operands and the speeds D8345-D8347; None when a speed is out
    of range (the instruction then ends abnormally, M8329)."""
    n = req.channel
    if req.dog is None or req.zero is None:
        raise StateError(f"DSZR on Y{n:03o}: the DOG and zero-signal operands are missing")
    d = d_block(n)
    creep_hz = to_s16(memory.d[d + D_CREEP])
    fast_hz = memory.get_s32("D", d + D_ZERO_RETURN)
    # R: both speeds within the instruction range and creep not above the return speed.
    if not MIN_FREQ_HZ <= creep_hz <= fast_hz <= MAX_FREQ_HZ:
        return None
    return ZeroReturn(
        dog_table=req.dog.kind,
        dog_index=req.dog.index,
        zero_table=req.zero.kind,
        zero_index=req.zero.index,
        fast_hz=fast_hz,
        creep_hz=creep_hz,
    )


def start_zero_return(
    zr: ZeroReturn, profile: PulseProfile, ramp: Ramp, memory: DeviceMemory, mb: int
) -> bool:
    """Choose case A, B or C from the inputs now and start; returns the first direction."""
    m = memory.m
    # M8342 OFF: return toward decreasing current value (S; R for the default).
    zr.home_forward = bool(m[mb + M_ZERO_RETURN_FORWARD])
    dog, zero = zr.inputs(memory, mb)
    zr.dog_prev, zr.zero_prev = dog, zero
    origin_limit = m[mb + (M_FORWARD_LIMIT if zr.home_forward else M_REVERSE_LIMIT)]
    if dog:  # case B: leave the DOG away from the origin first, then C's end
        zr.phase = Phase.ESCAPE
        zr.seen_dog = True
        profile.start_run(zr.fast_hz, ramp)
        return not zr.home_forward
    if origin_limit:  # case C, already standing on the origin-side limit
        zr.phase = Phase.ESCAPE
        zr.seen_dog = False
        profile.start_run(zr.fast_hz, ramp)
        return not zr.home_forward
    zr.phase = Phase.FAST  # case A (or C before its limit is met)
    profile.start_run(zr.fast_hz, ramp)
    return zr.home_forward


def step_zero_return(
    zr: ZeroReturn, profile: PulseProfile, ramp: Ramp, memory: DeviceMemory, mb: int
) -> bool | None:
    """Once per scan, before the interval's pulses. Returns a new direction, or None."""
    m = memory.m
    dog, zero = zr.inputs(memory, mb)
    toward = zr.home_forward
    origin_limit = m[mb + (M_FORWARD_LIMIT if toward else M_REVERSE_LIMIT)]
    far_limit = m[mb + (M_REVERSE_LIMIT if toward else M_FORWARD_LIMIT)]
    new_direction: bool | None = None
    phase = zr.phase
    if phase is Phase.FAST:
        if dog and not zr.dog_prev:  # the DOG's front end: decelerate to creep
            profile.change_speed(zr.creep_hz, ramp)
            zr.phase = Phase.DOG
        elif origin_limit:
            if zr.searched:  # the DOG was passed on the search but not met on the return
                _fail(zr, profile, ramp)
            else:  # case C: the DOG search
                profile.decelerate_stop(ramp)
                zr.phase = Phase.STOP_ESCAPE
    elif phase is Phase.DOG or phase is Phase.ARMED:
        if origin_limit:
            _fail(zr, profile, ramp)
        elif phase is Phase.DOG:
            if not dog:  # the DOG's rear end (ON -> OFF): zero signals count from here
                zr.phase = Phase.ARMED
        elif zero and not zr.zero_prev:  # the first zero signal after the DOG's rear end
            profile.stop_now()  # the stop at the zero signal has no ramp
            zr.phase = Phase.DONE
    elif phase is Phase.STOP_ESCAPE:
        if not profile.busy:
            zr.phase = Phase.ESCAPE_START
            new_direction = not toward
    elif phase is Phase.ESCAPE_START:
        profile.start_run(zr.fast_hz, ramp)
        zr.seen_dog = False
        zr.phase = Phase.ESCAPE
    elif phase is Phase.ESCAPE:
        if far_limit:
            _fail(zr, profile, ramp)  # both limits met: abnormal end
        elif dog:
            zr.seen_dog = True
        elif zr.seen_dog:
            profile.decelerate_stop(ramp)
            zr.phase = Phase.STOP_RETURN
    elif phase is Phase.STOP_RETURN:
        if not profile.busy:
            zr.phase = Phase.RETURN_START
            new_direction = toward
    elif phase is Phase.RETURN_START:
        profile.start_run(zr.fast_hz, ramp)  # a normal return, at zero-return speed
        zr.searched = True
        zr.phase = Phase.FAST
    zr.dog_prev, zr.zero_prev = dog, zero
    return new_direction


def _fail(zr: ZeroReturn, profile: PulseProfile, ramp: Ramp) -> None:
    profile.decelerate_stop(ramp)
    zr.phase = Phase.FAILED
