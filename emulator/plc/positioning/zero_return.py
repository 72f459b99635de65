"""DSZR (FNC150) zero return with DOG search: the sequence of speeds and reversals.

docs/hardware.md#positioning-instructions and the paper's section 3 (origin return):
  (A) in front of the DOG: zero-return speed toward the origin, DOG rising edge, decelerate to
      creep, first zero-signal rising edge once at creep, stop, current value cleared;
  (B) DOG already ON at start: DOG search (docs/hardware.md#positioning-instructions, R):
      zero-return speed away from the origin until the DOG turns OFF, then as C's end (decelerate,
      reverse, creep toward the origin, DOG ON, zero signal, stop). So a return started on the DOG,
      even a hair past the zero point it stopped at last time, comes back to that zero point, not to
      the next one;
  (C) beyond the DOG: the origin-side limit (M8344 for a negative return) turns ON,
      decelerate, reverse, zero-return speed away from the origin until the DOG has turned ON
      and OFF again, decelerate, reverse, creep toward the origin, DOG ON, zero signal, stop.
  Both limits met: abnormal end (M8329).

The DOG and zero inputs are sampled once per scan (the X image), at the start of the next
`advance`. So the stop at the zero signal takes effect at the interval after the scan that
saw the edge: at most one scan of creep pulses pass the zero point (at 1 kHz creep and a 1 ms
scan, at most one pulse), which is how "stop within 1 ms" is met. A reversal waits one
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
    FAST = "fast"  # toward the origin at zero-return speed, looking for the DOG
    TO_CREEP = "to_creep"  # DOG seen: decelerating to creep
    CREEP_ZERO = "creep_zero"  # at creep toward the origin, waiting for a zero-signal edge
    STOP_ESCAPE = "stop_escape"  # origin-side limit hit: stopping before reversing
    ESCAPE_START = "escape_start"  # reversed; starts away from the origin next interval
    ESCAPE = "escape"  # away from the origin at zero-return speed until the DOG is passed
    STOP_CREEP = "stop_creep"  # DOG passed: stopping before reversing again
    CREEP_START = "creep_start"  # reversed; starts creeping toward the origin next interval
    CREEP_TO_DOG = "creep_to_dog"  # creeping toward the origin until the DOG turns ON
    DONE = "done"  # zero signal: stopped, current value cleared
    FAILED = "failed"  # abnormal end (both limits, or a limit at creep)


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
        if dog and not zr.dog_prev:
            profile.change_speed(zr.creep_hz, ramp)
            zr.phase = Phase.TO_CREEP
        elif origin_limit:
            profile.decelerate_stop(ramp)
            zr.phase = Phase.STOP_ESCAPE
    elif phase is Phase.TO_CREEP:
        if origin_limit:
            _fail(zr, profile, ramp)
        elif profile.cruising():
            zr.phase = Phase.CREEP_ZERO  # edges count from the next sample on
    elif phase is Phase.CREEP_ZERO or phase is Phase.CREEP_TO_DOG:
        if origin_limit:
            _fail(zr, profile, ramp)
        elif phase is Phase.CREEP_TO_DOG:
            if dog:
                zr.phase = Phase.CREEP_ZERO
        elif zero and not zr.zero_prev:
            profile.stop_now()  # the stop at the zero signal has no ramp ("within 1 ms")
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
            zr.phase = Phase.STOP_CREEP
    elif phase is Phase.STOP_CREEP:
        if not profile.busy:
            zr.phase = Phase.CREEP_START
            new_direction = toward
    elif phase is Phase.CREEP_START:
        profile.start_run(zr.creep_hz, ramp)
        zr.phase = Phase.CREEP_TO_DOG
    zr.dog_prev, zr.zero_prev = dog, zero
    return new_direction


def _fail(zr: ZeroReturn, profile: PulseProfile, ramp: Ramp) -> None:
    profile.decelerate_stop(ramp)
    zr.phase = Phase.FAILED
