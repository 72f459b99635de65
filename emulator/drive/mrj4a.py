"""MR-J4-A servo amplifier in position control: the MRJ4A device, wiring its parts together.

Parts: params (constants, DriveParams, validation), lines (PA13 input decoding), state (state
machine and its table, plain-data state, snapshots), motion (loop and coast integrals); here
the gear, the per-interval step, outputs (RD, INP, ZSP, ALM, OP). Each rule of the model lives
once, in its part: advance() calls them and restates none (tests/emulator/drive/
test_recording.py holds the behaviour against a frozen recording).
Their public names are re-exported (`from emulator.drive.mrj4a import DriveParams, MRJ4A`).
"HW" rows are in docs/hardware.md#mr-j4-a; docs/drive.md explains
every modelling choice (tag R = assumed, configurable).

Sign conventions: "forward" is the command's sense (forward pulses, LSP); the shaft turns CCW
(position_enc grows) for forward commands when PA14 = 0 and CW when PA14 = 1. Positions are
kept in shaft sense; the monitor shows the drive's display sense (command sense).
"""

from __future__ import annotations

import math
from dataclasses import replace
from math import floor
from typing import Any

from cellspec.errors import DeviceError, ParameterError, StateError
from emulator.drive.lines import (
    FILTER_LIMIT_PPS,
    PA13_FORM_SIGN,
    decode_lines,
    line_decoder,
    pa13_filter_pps,
    pa13_form,
)
from emulator.drive.motion import coast, follow, quiet_intervals, z_entry, z_window_hit
from emulator.drive.params import (
    AL_COMMAND_FREQUENCY,
    AL_ERROR_EXCESSIVE,
    AL_PARAMETER,
    ENCODER_PULSES_PER_REV,
    GEAR_RATIO_MAX,
    GEAR_RATIO_MIN,
    GEAR_TERM_MAX,
    PA21_INITIAL,
    RD_DELAY_NS,
    RENAMED,
    VALIDATORS,
    WARN_FORCED_STOP,
    WARN_STROKE_END,
    Z_PHASE_WIDTH_ENC,
    DriveParams,
    pa21_selects_pa05,
)
from emulator.drive.state import (
    TRANSITIONS,
    DriveCore,
    DriveEvent,
    DriveInputs,
    DriveMonitor,
    DriveState,
    DriveStateMachine,
    parse_snapshot,
    snapshot_data,
)
from emulator.signals import ZERO_STOP_CLEAR, LineSignal

__all__ = [
    "AL_COMMAND_FREQUENCY",
    "AL_ERROR_EXCESSIVE",
    "AL_PARAMETER",
    "ENCODER_PULSES_PER_REV",
    "FILTER_LIMIT_PPS",
    "GEAR_RATIO_MAX",
    "GEAR_RATIO_MIN",
    "GEAR_TERM_MAX",
    "MRJ4A",
    "PA21_INITIAL",
    "RD_DELAY_NS",
    "RENAMED",
    "TRANSITIONS",
    "VALIDATORS",
    "WARN_FORCED_STOP",
    "WARN_STROKE_END",
    "Z_PHASE_WIDTH_ENC",
    "DriveCore",
    "DriveEvent",
    "DriveInputs",
    "DriveMonitor",
    "DriveParams",
    "DriveState",
    "decode_lines",
    "pa21_selects_pa05",
]

# DriveState members as module constants: an Enum member lookup through the class costs
# ~0.1 us in Python 3.11, and advance() and the outputs test the state every scan.
_SERVO_ON = DriveState.SERVO_ON
_OFF = DriveState.OFF
_READY = DriveState.READY
_REST_SNAP_ENC = 1e-3  # droop this small at zero command speed is settled (numerical only)


class MRJ4A(DriveStateMachine):
    """One MR-J4-A amplifier and its motor. The cell calls set_inputs() (on a change) and
    advance() once per interval, then reads outputs() and position_enc; see docs/drive.md.
    The input terminals and the state machine are in the base, DriveStateMachine."""

    def __init__(self, params: DriveParams | None = None, *, name: str = "") -> None:
        self.name = name
        self._p = params if params is not None else DriveParams()
        self._in = DriveInputs()
        self._s = DriveCore()
        self._derive()

    def _derive(self) -> None:
        """Cache what advance() and the outputs need from the parameters (recomputed whenever
        they change); drops advance()'s caches (_written, _set_interval)."""
        p = self._p
        self._cmx, self._cdv = p.gear()
        self._dir = -1 if p.pa14 else 1  # shaft sense of a forward command
        self._gear_step = self._dir * self._cmx  # cmd_num per command pulse (exact, int)
        self._wmax = p.max_speed_rpm * ENCODER_PULSES_PER_REV / 60.0  # enc/s
        self._kp = p.kp_rad_s
        self._decel = self._wmax / (p.pc51 / 1000.0) if p.pc51 else math.inf
        self._limit_pps = min(pa13_filter_pps(p.pa13), p.max_input_pps)
        self._decode = line_decoder(p.pa13)
        self._sign_form = pa13_form(p.pa13) == PA13_FORM_SIGN
        self._alarm_enc = p.pc43 * ENCODER_PULSES_PER_REV
        self._inp_limit = p.pa10 * self._cmx  # INP: |droop| × CDV ≤ PA10 × CMX
        self._dt_ns: int | None = None  # no interval cached: the next advance() computes it
        self._t = 0.0
        self._limit_dt = 0
        self._written()

    def _set_interval(self, dt_ns: int) -> None:
        """Check dt_ns and cache what depends only on it and the parameters: the interval in
        s and the AL.35 bound."""
        if dt_ns <= 0:
            raise DeviceError(f"{self._tag()}advance: dt_ns={dt_ns} must be > 0")
        self._t = dt_ns * 1e-9
        self._limit_dt = self._limit_pps * dt_ns
        self._dt_ns = dt_ns

    # ---- configuration ---------------------------------------------------------------
    @property
    def params(self) -> DriveParams:
        return self._p

    def set_parameter(self, name: str, value: int) -> None:
        """Set one PA/PC parameter (servo off only): StateError otherwise, ParameterError for
        a value outside its range; nothing changes on error."""
        key = name.upper()
        if key in RENAMED:
            raise ParameterError(f"{self._tag()}{name}: use {RENAMED[key][0]}: {RENAMED[key][1]}")
        if key not in VALIDATORS:
            raise ParameterError(
                f"{self._tag()}{name}: no such parameter ({', '.join(VALIDATORS)})"
            )
        if self._s.state in (_OFF, _SERVO_ON):
            raise StateError(
                f"{self._tag()}{key} can only be set while powered with the servo off "
                f"(state {self._s.state.value})"
            )
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"{self._tag()}{key}={value!r}: must be an int")
        try:
            self._p = replace(self._p, **{key.lower(): value})
        except ParameterError as err:
            raise ParameterError(f"{self._tag()}{err}") from None
        self._derive()

    # ---- integration -----------------------------------------------------------------
    def advance(self, dt_ns: int, pp: LineSignal, np: LineSignal) -> None:
        """Integrate one interval of dt_ns with what PP and NP carried over it.

        The rules are the reference functions, called as they are: the PA13 line decoder
        (line_decoder, AL.35's count too), follow (the position loop), z_window_hit (OP),
        coast (servo off). What is shaped for speed (4 drives × 1000 scans per simulated
        second) only skips work whose result is known: the interval's constants and the
        decoder are cached (_derive, _set_interval), an interval in which nothing arrived
        takes no count, and a drive servo-locked at rest with nothing written since returns
        at once. It leaves the outputs in _out, the very tuple
        in _rest too when servo-locked at rest (see _written)."""
        if dt_ns != self._dt_ns:  # a new interval length (the cached one is always valid)
            self._set_interval(dt_ns)
        s = self._s
        s.last_dt_ns = dt_ns
        if not (pp.pulses or np.pulses) and pp.level == s.pp_level and np.level == s.np_level:
            # Nothing arrived: no count in any form, no AL.35.
            if self._out is self._rest:
                return  # still servo-locked at rest, and nothing written since: no change
            self._out = None
            s.over_frequency = False
            p0 = s.position_f
            if (
                s.state is _SERVO_ON
                and s.speed_enc_s == 0.0
                and p0 == s.cmd_base_enc + s.cmd_num // self._cdv
            ):  # servo-locked at rest: only OP can be on (sitting on a Z-phase)
                s.last_net_pls = 0
                s.op = z_window_hit(p0, p0)
                self._rest = self.outputs()  # kept (_out is _rest) until something is written
                return
            net = 0
        else:
            self._out = None
            net = self._command_count(pp, np)
            p0 = s.position_f
        if s.state is not _SERVO_ON:
            self._coast(p0, dt_ns)
            return
        # Servo on: accept the command pulses (exact: the gear's remainder stays in cmd_num).
        s.last_net_pls = net
        c0 = c1 = s.cmd_base_enc + s.cmd_num // self._cdv
        if net:
            s.cum_command_pls += net
            s.cmd_num += net * self._gear_step
            c1 = s.cmd_base_enc + s.cmd_num // self._cdv
        e0 = c0 - p0
        i = self._in
        if not (i.lsp and i.lsn):  # a stroke end open: a droop toward it is dropped
            c0, c1, e0 = self._stroke_end_droop(c0, c1, e0, p0)
        # The position loop moves the shaft; OP: a Z-phase window touched by the span swept,
        # [p0, p1] and the point where the shaft reversed (droop 0 there), if it did.
        if s.blocked or (e0 == 0.0 and c1 == c0):
            p1 = p0  # locked, or at rest: nothing to integrate
            speed = 0.0
            lo = hi = p0
        else:
            v = (c1 - c0) / self._t
            e1, speed, turn = follow(e0, v, self._t, self._kp, self._wmax)
            p1 = c1 - e1
            if c1 == c0 and (abs(e1) < _REST_SNAP_ENC or p1 == p0):
                p1, speed = float(c1), 0.0  # settled (float resolution): rest exactly
            lo, hi = (p0, p1) if p0 <= p1 else (p1, p0)
            if turn >= 0.0:
                turn_pos = c0 + v * turn
                lo, hi = min(lo, turn_pos), max(hi, turn_pos)
        s.speed_enc_s = speed
        s.position_f = p1
        s.op = op = z_window_hit(lo, hi)
        if abs(c1 - p1) > self._alarm_enc:  # AL.52 error excessive (HW)
            self._raise_alarm(AL_ERROR_EXCESSIVE)  # (which drops _out)
            return
        # Still servo on, the command at c1: the outputs as outputs() would work them out.
        inp = abs(c1 - floor(p1 + 0.5)) * self._cdv <= self._inp_limit
        self._out = (op, inp, s.alarm is None, True)

    def advance_to_zero_stop(self, dt_ns: int, pp: LineSignal, np: LineSignal) -> None:
        """advance() for an interval whose pulse generator stops at this drive's Z phase (the
        lines' zero_stop, emulator/signals.py; docs/drive.md "Outputs"). Where the shaft, as
        advance() would move it, enters a Z window inside the interval (the first time,
        `z_entry`), only the pulses before that moment arrive (the interval's pulses spread
        evenly, as advance() takes them), the clear signal acts there with ZERO_STOP_CLEAR
        (droop dropped, as a CR edge; CR then reads ON), the rest of the interval carries no
        pulses, and OP is ON for the interval. Without an entry: advance() as it is."""
        t_ns = self._z_entry_ns(dt_ns, pp, np)
        if t_ns is None:
            self.advance(dt_ns, pp, np)
            return
        head_pp = LineSignal(pp.pulses * t_ns // dt_ns, pp.level)
        head_np = LineSignal(np.pulses * t_ns // dt_ns, np.level)
        self.advance(t_ns, head_pp, head_np)
        if ZERO_STOP_CLEAR in (pp.zero_stop, np.zero_stop) and self._s.state is _SERVO_ON:
            self._follow_feedback()
            self._in.cr = True  # the clear output is ON from here (no second edge)
        if t_ns < dt_ns:
            self.advance(dt_ns - t_ns, LineSignal(0, pp.level), LineSignal(0, np.level))
        self._s.op = True  # the interrupt saw the Z phase in this interval
        self._out = None

    def _z_entry_ns(self, dt_ns: int, pp: LineSignal, np: LineSignal) -> int | None:
        """When (ns into the interval, 1..dt_ns) the shaft would first enter a Z window if it
        followed these lines over dt_ns; None if it would not, or if it does not follow freely
        (servo off, blocked, at a stroke end)."""
        s, i = self._s, self._in
        if s.state is not _SERVO_ON or s.blocked or not (i.lsp and i.lsn) or dt_ns <= 0:
            return None
        fwd, rev, _ = self._decode(s.pp_level, s.np_level, pp, np)
        c0 = s.cmd_base_enc + s.cmd_num // self._cdv
        c1 = s.cmd_base_enc + (s.cmd_num + (fwd - rev) * self._gear_step) // self._cdv
        t = dt_ns * 1e-9
        hit = z_entry(s.position_f, c0, (c1 - c0) / t, t, self._kp, self._wmax)
        if hit is None:
            return None
        return min(dt_ns, max(1, math.ceil(hit * 1e9)))

    def _command_count(self, pp: LineSignal, np: LineSignal) -> int:
        """The net command count of an interval in which something arrived (the PA13 line
        decoder), pulses toward an open stroke end dropped per line (HW LSP/LSN); updates the
        rest levels and AL.35 (the line's pulses beyond the PA13 filter or the input's limit,
        HW)."""
        s, i = self._s, self._in
        fwd, rev, pulses = self._decode(s.pp_level, s.np_level, pp, np)
        s.pp_level, s.np_level = pp.level, np.level
        s.over_frequency = pulses * 1_000_000_000 > self._limit_dt
        if s.over_frequency and s.state is _SERVO_ON:
            self._raise_alarm(AL_COMMAND_FREQUENCY)
        if s.state is not _SERVO_ON and s.state is not _OFF:
            s.lost_command_pls += fwd + rev  # RD off: the drive does not follow them (HW RD)
        if not i.lsp:
            fwd = 0
        if not i.lsn:
            rev = 0
        return fwd - rev

    def _coast(self, p0: float, dt_ns: int) -> None:
        """The rest of advance() with the servo off: coast to a stop, the command follows;
        READY with SON on counts the RD delay and turns the servo on at its end (HW RD, R)."""
        s = self._s
        s.last_net_pls = 0
        p1 = coast(s, self._t, p0, self._decel)
        self._follow_feedback()  # (which drops _out)
        lo, hi = (p0, p1) if p0 <= p1 else (p1, p0)
        s.op = s.state is not _OFF and z_window_hit(lo, hi)
        if s.state is _READY and self._in.son:
            s.son_wait_ns += dt_ns
            if s.son_wait_ns >= RD_DELAY_NS:
                self._base_on()

    def at_rest(self) -> bool:
        """Servo-locked at rest with nothing written since: an advance() with no pulse and
        the same line levels changes nothing (its first test returns at once)."""
        return self._out is not None and self._out is self._rest

    def promise(self) -> tuple[int, int, int, int, int]:
        """(quiet, cap, lo, hi, step): after an advance(), for how many further intervals of
        the same length, rest levels and terminals, each with at most `cap` pulses on either
        line, the outputs (OP, INP, ALM, RD) stay as they are now, and the shaft (position_enc)
        stays inside [lo, hi], within `step` enc per interval of where it stands now (negative:
        moving down); a zero stop then changes nothing (no Z phase is met). What the field
        link's master need not wait for (docs/services.md, "Answers known in advance"); the
        bounds are motion.quiet_intervals'. Made only for a moving drive that follows freely:
        servo on, no alarm, OP OFF, pulse train + sign (the direction is the sign line's
        level), every terminal as in normal running, not at rest. (0, 0, p, p, 0) where
        nothing is promised."""
        s, i = self._s, self._in
        pos = floor(s.position_f + 0.5)
        if (
            s.state is not _SERVO_ON
            or s.alarm is not None
            or s.blocked
            or s.op
            or s.over_frequency
            or not self._sign_form
            or not (i.son and i.lsp and i.lsn and i.em2)
            or i.res
            or i.cr
            or self._dt_ns is None
            or self._out is self._rest  # at rest: the rest rule says more (at_rest)
        ):
            return 0, 0, pos, pos, 0
        fwd, _, _ = self._decode(
            s.pp_level, s.np_level, LineSignal(1, s.pp_level), LineSignal(0, s.np_level)
        )
        dc = 1 if (fwd > 0) == (self._gear_step > 0) else -1
        n = abs(s.last_net_pls)  # the cap: room for a ramp (+1 pulse per interval and more)
        cap = min(n + n // 2 + 1, self._limit_dt // 1_000_000_000) if n else 0
        p0 = s.position_f
        u0 = (s.cmd_base_enc + s.cmd_num // self._cdv - p0) * dc
        if u0 < 0.0:  # settling from the other side (the sign line has turned): a still command
            dc, u0, cap = -dc, -u0, 0
        t = self._t
        vc = (cap * self._cmx / self._cdv + 1.0) / t if cap else 0.0
        quiet, travel, rate = quiet_intervals(
            u0, p0, dc, t, self._kp, self._wmax, vc, self.outputs()[1],
            self._inp_limit / self._cdv, self._alarm_enc,
        )  # fmt: skip
        if not quiet:
            return 0, 0, pos, pos, 0
        lo, hi = (p0, p0 + travel) if dc > 0 else (p0 - travel, p0)
        step = math.ceil(rate) + 1
        return quiet, cap, floor(lo) - 1, math.ceil(hi) + 1, step if dc > 0 else -step

    # ---- outputs -----------------------------------------------------------------------
    def outputs(self) -> tuple[bool, bool, bool, bool]:
        """(OP, INP, ALM, RD): exactly what the properties op, inp, alm and rd return, in one
        call for the cell's per-scan input refresh. Usually the tuple advance() left; worked
        out (and kept) only after something else wrote the drive (_written)."""
        out = self._out
        if out is None:
            s = self._s
            if s.state is _SERVO_ON:
                droop = s.cmd_base_enc + s.cmd_num // self._cdv - floor(s.position_f + 0.5)
                inp = abs(droop) * self._cdv <= self._inp_limit
                out = (s.op, inp, s.alarm is None, True)
            else:
                out = (s.op, False, s.state is not _OFF and s.alarm is None, False)
            self._out = out
        return out

    @property
    def position_enc(self) -> int:
        """Shaft position, encoder pulses since the model was built (not wrapped)."""
        return floor(self._s.position_f + 0.5)

    @property
    def position_continuous_enc(self) -> float:
        """Shaft position as the model integrates it, encoder pulses, shaft sense (float, not
        rounded): finer than position_enc, for tests and analysis. Read-only."""
        return self._s.position_f

    @property
    def command_position_enc(self) -> int:
        s = self._s
        return s.cmd_base_enc + s.cmd_num // self._cdv

    @property
    def droop_enc(self) -> int:
        """Command minus feedback, encoder pulses, shaft sense."""
        return self.command_position_enc - self.position_enc

    @property
    def rd(self) -> bool:
        """Ready: servo on, RD_DELAY_NS after SON (HW RD, R)."""
        return self._s.state is _SERVO_ON

    @property
    def lost_command_pls(self) -> int:
        """Command pulses that arrived while the drive was powered with RD off (before RD
        after SON, servo off, alarm, forced stop): not followed, counted since the drive was
        built (snapshot core `lost_command_pls`)."""
        return self._s.lost_command_pls

    @property
    def inp(self) -> bool:
        """|droop| ≤ PA10 command pulses (compared exactly in encoder pulses), servo on.
        (outputs()[1].)"""
        return self.outputs()[1]

    @property
    def zsp(self) -> bool:
        rpm = abs(self._s.speed_enc_s) * 60.0 / ENCODER_PULSES_PER_REV
        return self._s.state is not _OFF and rpm <= self._p.pc17

    @property
    def alm(self) -> bool:
        """The ALM output as wired: ON = no alarm (normally closed; OFF also when unpowered)."""
        return self.outputs()[2]

    @property
    def op(self) -> bool:
        """Z-phase seen (at or crossed) during the last interval: a stretched pulse."""
        return self._s.op

    @property
    def alarm(self) -> int | None:
        return self._s.alarm

    @property
    def warning(self) -> int | None:
        """AL.E6 while EM2 is open, else AL.99 while a stroke end is open (powered only)."""
        if self._s.state is _OFF:
            return None
        if not self._in.em2:
            return WARN_FORCED_STOP
        if not (self._in.lsp and self._in.lsn):
            return WARN_STROKE_END
        return None

    def monitor(self) -> DriveMonitor:
        s, d = self._s, self._dir
        pos = self.position_enc
        return DriveMonitor(
            cumulative_feedback_pls=d * (pos - s.feedback_origin_enc),
            cumulative_command_pls=s.cum_command_pls,
            droop_pls=d * self.droop_enc,
            command_pulse_frequency_kpps=s.last_net_pls * 1e6 / s.last_dt_ns,
            motor_speed_rpm=d * s.speed_enc_s * 60.0 / ENCODER_PULSES_PER_REV,
            position_within_rev_pls=pos % ENCODER_PULSES_PER_REV,
        )

    # ---- snapshot ----------------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """Plain data (JSON-friendly) that restore() turns back into this exact drive."""
        return snapshot_data(self.name, self._p, self._in, self._s)

    def restore(self, data: dict[str, Any]) -> None:
        """Replace the whole state with a snapshot(); nothing changes if it is malformed."""
        try:
            params, inputs, core = parse_snapshot(data)
        except (KeyError, TypeError, ValueError) as err:
            raise StateError(f"{self._tag()}restore: malformed snapshot ({err!r})") from None
        self.name = str(data.get("name", self.name))
        self._p, self._in, self._s = params, inputs, core
        self._derive()
