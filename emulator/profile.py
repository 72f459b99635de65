"""Trapezoid pulse-profile engine shared by the FX3U Y000-Y002 channels and the FX2N-1PG.

Everything that decides *when* a pulse happens lives here; the callers decide *why* (which
instruction, which direction, which stop condition). One engine serves both devices so the
trapezoid is written once.

How it stays exact. A plan is a list of segments of constant acceleration. Each is compiled,
once, into integers so that the position since the plan's origin is

    position_pls(t_ns) = (a + b*t + c*t*t) // k        (exact floor, integer t in ns)

with a, b, c, k integers (fractions.Fraction is used only while building a plan, at segment
boundaries). A pulse is emitted when the floor steps up, so every interval's count is the
difference of two floors of the same exact function: whole pulses, fractions carried, none lost
or doubled over any split of time (docs/cell.md "Determinism").

Kinematics (docs/hardware.md#fx3u-positioning, S): the acceleration slope is fixed by
(max - bias) / accel time and the deceleration slope by (max - bias) / decel time, whatever
speed is commanded; a move starts and ends at the bias speed (or at the commanded speed when
that is lower), and a move too short to reach its speed becomes a triangle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from math import ceil, isqrt, lcm
from typing import Any

from cellspec.errors import ParameterError, StateError
from emulator.signals import IDLE, LineSignal

NS_PER_S = 1_000_000_000
NS_PER_MS = 1_000_000
FOREVER_NS = 1 << 62  # end time of an open-ended segment (about 146 years of virtual time)

# The triangle's peak speed is irrational in general; it is rounded down to this many
# fractional bits of a hertz, and the shortfall (well under one nanosecond of motion) is run
# as a short cruise at the peak, so the move still ends exactly on its last pulse.
_PEAK_FRACTION_BITS = 16

# LineSignal is frozen (slow to build) and a steady speed repeats its counts: reuse them.
_LINES_CACHED = 4096


class _Lines(dict[int, LineSignal]):
    """Pulse count -> shared LineSignal; a count not seen yet is built (and kept, up to
    _LINES_CACHED of them) by `__missing__`."""

    def __missing__(self, pulses: int) -> LineSignal:
        line = LineSignal(pulses=pulses)
        if len(self) < _LINES_CACHED:
            self[pulses] = line
        return line


_LINES = _Lines({0: IDLE})

# pulse_line(pulses): a pulse line (rests OFF) that carried `pulses` pulses; shared instances.
# The dict's own __getitem__, so a count already seen costs no Python frame (every output
# asks for one every scan).
pulse_line: Callable[[int], LineSignal] = _LINES.__getitem__


# (end_ns, a, b, c, k): position_pls(t) = (a + b*t + c*t*t) // k for t < end_ns
Segment = tuple[int, int, int, int, int]


@dataclass(frozen=True, slots=True)
class Ramp:
    """Speed limits and ramp times a move is planned with (FX3U D8342-D8349, 1PG #4-#6, #15).

    An accel/decel time of 0 ms means an instant speed step (no ramp).
    """

    bias_hz: int
    max_hz: int
    accel_time_ms: int
    decel_time_ms: int

    def __post_init__(self) -> None:
        if self.max_hz <= 0:
            raise ParameterError(f"maximum speed {self.max_hz} Hz: must be positive")
        if not 0 <= self.bias_hz <= self.max_hz:
            raise ParameterError(
                f"bias speed {self.bias_hz} Hz: must be between 0 and the maximum "
                f"speed {self.max_hz} Hz"
            )
        for name, value in (
            ("acceleration", self.accel_time_ms),
            ("deceleration", self.decel_time_ms),
        ):
            if value < 0:
                raise ParameterError(f"{name} time {value} ms: must not be negative")

    def accel_slope(self) -> Fraction | None:
        """Acceleration in pulses/ns² (None = instant)."""
        return _slope(self.max_hz - self.bias_hz, self.accel_time_ms)

    def decel_slope(self) -> Fraction | None:
        """Deceleration in pulses/ns² (None = instant)."""
        return _slope(self.max_hz - self.bias_hz, self.decel_time_ms)


def _slope(span_hz: int, time_ms: int) -> Fraction | None:
    # (max - bias) / time, Hz per ns, then per ns again to get pulses/ns².
    if time_ms == 0 or span_hz <= 0:
        return None
    return Fraction(span_hz, time_ms * NS_PER_MS * NS_PER_S)


def _ramp_distance(v_from: Fraction, v_to: Fraction, slope: Fraction | None) -> Fraction:
    if slope is None:
        return Fraction(0)
    return abs(v_to * v_to - v_from * v_from) / (2 * slope)


class _Plan:
    """Builds segments from an exact state (time, position, velocity), all Fractions."""

    __slots__ = ("segments", "t", "v", "x")

    def __init__(self, x: Fraction, v: Fraction) -> None:
        self.t = Fraction(0)
        self.x = x
        self.v = v
        self.segments: list[Segment] = []

    def _push(self, duration: Fraction | None, acc: Fraction) -> None:
        t0, x0, v0 = self.t, self.x, self.v
        c = acc / 2
        b = v0 - acc * t0
        a = x0 - v0 * t0 + c * t0 * t0
        k = lcm(a.denominator, b.denominator, c.denominator)
        if duration is None:
            end = FOREVER_NS
        else:
            self.t = t0 + duration
            self.x = x0 + v0 * duration + c * duration * duration
            self.v = v0 + acc * duration
            end = ceil(self.t)
        self.segments.append(
            (
                end,
                a.numerator * (k // a.denominator),
                b.numerator * (k // b.denominator),
                c.numerator * (k // c.denominator),
                k,
            )
        )

    def ramp_to(self, v_target: Fraction, slope: Fraction | None) -> None:
        if v_target == self.v:
            return
        if slope is None:
            self.v = v_target  # instant step; position stays continuous
            return
        acc = slope if v_target > self.v else -slope
        self._push(abs(v_target - self.v) / slope, acc)

    def cruise(self, distance: Fraction) -> None:
        if distance > 0:
            self._push(distance / self.v, Fraction(0))

    def cruise_forever(self) -> None:
        self._push(None, Fraction(0))

    def finish(self) -> None:
        self.segments.append((FOREVER_NS, self.x.numerator, 0, 0, self.x.denominator))


def _triangle_peak(
    v_start: Fraction, distance: Fraction, accel: Fraction | None, decel: Fraction | None
) -> Fraction:
    """Largest speed on a 2^-16 Hz grid not above the exact triangle peak.

    Exact peak: d = (vp² - vs²)/(2a) + (vp² - vs²)/(2d)  =>  vp² = vs² + 2·d / (1/a + 1/d).
    """
    inverse = (1 / accel if accel is not None else 0) + (1 / decel if decel is not None else 0)
    peak_sq_hz = (v_start * v_start + 2 * distance / inverse) * NS_PER_S * NS_PER_S
    scaled = isqrt(int(peak_sq_hz * (1 << (2 * _PEAK_FRACTION_BITS))))
    return Fraction(scaled, (1 << _PEAK_FRACTION_BITS) * NS_PER_S)


@dataclass(slots=True)
class PulseProfile:
    """One pulse generator's motion plan and its progress, in the direction of travel.

    Positions count pulses since the plan's origin; the caller applies the direction sign.
    """

    segments: tuple[Segment, ...] = ()
    index: int = 0
    t_ns: int = 0
    done_pls: int = 0
    busy: bool = False
    end_num: int = 0  # exact stop time of a finite plan, end_num / end_den ns; end_den 0 = open
    end_den: int = 0

    # ---- planning (called between advances) ----
    def start_move(self, distance_pls: int, speed_hz: int, ramp: Ramp | None) -> None:
        """Plan a move of exactly `distance_pls` pulses at `speed_hz` (clamped to max speed).

        ramp None: a fixed-frequency move (PLSY: no ramp,
        docs/hardware.md#positioning-instructions).
        """
        if distance_pls < 0 or speed_hz <= 0:
            raise StateError(f"move of {distance_pls} pulses at {speed_hz} Hz: not plannable")
        if distance_pls == 0:
            self.stop_now()
            return
        v_hz, v_start_hz, accel, decel = _speeds(speed_hz, ramp)
        v = Fraction(v_hz, NS_PER_S)
        v_start = Fraction(v_start_hz, NS_PER_S)
        distance = Fraction(distance_pls)
        up = _ramp_distance(v_start, v, accel)
        down = _ramp_distance(v_start, v, decel)
        if up + down > distance:  # too short to reach the speed: triangle
            v = _triangle_peak(v_start, distance, accel, decel)
            up = _ramp_distance(v_start, v, accel)
            down = _ramp_distance(v_start, v, decel)
            if v <= 0:
                raise StateError(f"move of {distance_pls} pulses: triangle peak is zero")
        plan = _Plan(Fraction(0), v_start)
        plan.ramp_to(v, accel)
        plan.cruise(distance - up - down)
        plan.ramp_to(v_start, decel)
        plan.finish()
        self._load(plan)

    def start_run(self, speed_hz: int, ramp: Ramp | None) -> None:
        """Run at `speed_hz` (ramped up from bias) until told otherwise."""
        if speed_hz <= 0:
            raise StateError(f"run at {speed_hz} Hz: not plannable")
        v_hz, v_start_hz, accel, _ = _speeds(speed_hz, ramp)
        plan = _Plan(Fraction(0), Fraction(v_start_hz, NS_PER_S))
        plan.ramp_to(Fraction(v_hz, NS_PER_S), accel)
        plan.cruise_forever()
        self._load(plan)

    def change_speed(self, speed_hz: int, ramp: Ramp | None) -> None:
        """From the present state, ramp to `speed_hz` (accel or decel slope) and hold it.

        ramp None: step to `speed_hz` at once (PLSV without M8338, PLSY); the pending fraction
        of a pulse is kept, so the count stays exact across the change, and a finite move (a
        PLSY with a pulse count) keeps its end: the count taken at its start.
        """
        if not self.busy:
            raise StateError("change of speed on a stopped pulse generator")
        plan = self._rebase()
        if ramp is None:
            plan.ramp_to(Fraction(speed_hz, NS_PER_S), None)
            if self.end_den:  # finite (PLSY with a count): on to the same last pulse
                _, a, _, _, k = self.segments[-1]
                plan.cruise(Fraction(a, k) - self.done_pls - plan.x)
                plan.finish()
                self._load(plan)
                return
        else:
            target = Fraction(min(speed_hz, ramp.max_hz), NS_PER_S)
            plan.ramp_to(target, ramp.accel_slope() if target > plan.v else ramp.decel_slope())
        plan.cruise_forever()
        self._load(plan)

    def decelerate_stop(self, ramp: Ramp | None) -> None:
        """Decelerate with the decel slope to the bias speed, then stop (ramp None: at once)."""
        if not self.busy:
            return
        if ramp is None:
            self.stop_now()
            return
        plan = self._rebase()
        plan.ramp_to(min(plan.v, Fraction(ramp.bias_hz, NS_PER_S)), ramp.decel_slope())
        plan.finish()
        self._load(plan)

    def stop_now(self) -> None:
        """Stop with no ramp; a pulse in progress is abandoned (it never completes)."""
        self.segments = ()
        self.index = 0
        self.t_ns = 0
        self.done_pls = 0
        self.busy = False
        self.end_num = 0
        self.end_den = 0

    # ---- time ----
    def advance(self, dt_ns: int) -> int:
        """Pulses completed over the next `dt_ns` nanoseconds."""
        # (runs for every busy output every scan: the segment change is the rare branch, and a
        # cruise, c == 0, skips the square term; the floor is the same exact integer)
        if not self.busy:
            return 0
        t = self.t_ns + dt_ns
        end, a, b, c, k = self.segments[self.index]
        if t >= end:
            segments = self.segments
            i = self.index + 1
            end, a, b, c, k = segments[i]
            while t >= end:
                i += 1
                end, a, b, c, k = segments[i]
            self.index = i
        position = (a + t * (b + t * c)) // k if c else (a + t * b) // k
        n = position - self.done_pls
        self.t_ns = t
        self.done_pls = position
        if not b and not c:  # the final, constant segment: motion is over
            self.busy = False
        return n

    # ---- observation ----
    def speed_hz(self) -> Fraction:
        """Exact present speed."""
        if not self.busy:
            return Fraction(0)
        _, _, b, c, k = self.segments[self.index]
        return Fraction(b + 2 * c * self.t_ns, k) * NS_PER_S

    def cruising(self) -> bool:
        """True when holding an open-ended constant speed (a run that finished its ramp)."""
        if not self.busy:
            return False
        end, _, _, c, _ = self.segments[self.index]
        return end == FOREVER_NS and c == 0

    def motion_end_ns(self) -> Fraction | None:
        """Exact time (ns since the plan's origin) at which a finite plan stops; None if open."""
        if self.end_den == 0:
            return None
        return Fraction(self.end_num, self.end_den)

    # ---- internals ----
    def _rebase(self) -> _Plan:
        """A plan whose origin is now: the pending fraction of a pulse and the exact speed."""
        _, a, b, c, k = self.segments[self.index]
        t = self.t_ns
        x = Fraction(a + b * t + c * t * t, k) - self.done_pls
        return _Plan(x, Fraction(b + 2 * c * t, k))

    def _load(self, plan: _Plan) -> None:
        self.segments = tuple(plan.segments)
        self.index = 0
        self.t_ns = 0
        self.done_pls = 0
        self.busy = True
        finite = plan.segments[-1][0] == FOREVER_NS and plan.segments[-1][2:4] == (0, 0)
        self.end_num = plan.t.numerator if finite else 0
        self.end_den = plan.t.denominator if finite else 0

    def snapshot(self) -> dict[str, Any]:
        return {
            "segments": [list(s) for s in self.segments],
            "index": self.index,
            "t_ns": self.t_ns,
            "done_pls": self.done_pls,
            "busy": self.busy,
            "end": [self.end_num, self.end_den],
        }

    def restore(self, snap: dict[str, Any]) -> None:
        segments = tuple(_segment(s) for s in snap["segments"])
        index = int(snap["index"])
        if segments and not 0 <= index < len(segments):
            raise StateError(f"profile snapshot: segment index {index} out of range")
        self.segments = segments
        self.index = index
        self.t_ns = int(snap["t_ns"])
        self.done_pls = int(snap["done_pls"])
        self.busy = bool(snap["busy"]) and bool(segments)
        self.end_num, self.end_den = (int(v) for v in snap["end"])


def _segment(raw: Any) -> Segment:
    end, a, b, c, k = (int(v) for v in raw)
    if k <= 0:
        raise StateError(f"profile snapshot: segment denominator {k} must be positive")
    return (end, a, b, c, k)


def _speeds(speed_hz: int, ramp: Ramp | None) -> tuple[int, int, Fraction | None, Fraction | None]:
    """(run speed, start/end speed, accel slope, decel slope) for a command."""
    if ramp is None:
        return speed_hz, speed_hz, None, None
    v_hz = min(speed_hz, ramp.max_hz)
    return v_hz, min(ramp.bias_hz, v_hz), ramp.accel_slope(), ramp.decel_slope()
