"""FX3U built-in positioning on Y000-Y002: PLSY, DRVI, DRVA, DSZR and PLSV
(docs/hardware.md#positioning-instructions).

The CPU calls `PulseOutputs.execute` for every positioning instruction every scan; after END
the cell calls `advance`, which emits the pulses of the next interval. Pulse timing comes from
`emulator.profile`; this file decides which profile to run and when to change it (drive
contact, limit and stop flags, the DSZR sequence in `emulator.plc.positioning.zero_return`, the PLSV
steering in `emulator.plc.positioning.variable_speed`).

Special devices are read and written in `DeviceMemory` directly, Y000 at D8340/M8340, Y001
+10, Y002 +20 (the `D_*` / `M_*` offsets and the defaults are in
`emulator.plc.positioning.devices`, docs/hardware.md#fx3u-positioning). The channel
state (`Channel`, `Job`, `Outcome`, `KeyState`) is in `emulator.plc.positioning.state`.
Flags set by the program (limits, stop command, logic reverse) are sampled at the start of
each `advance`, i.e. once per scan after END, which is when the real CPU's END processing
would see them.
"""

from __future__ import annotations

from typing import Any

from cellspec.devices import DeviceRef
from cellspec.errors import DeviceError, StateError
from emulator.plc.devices import DeviceMemory
from emulator.plc.ports import PositioningRequest, PositioningResult
from emulator.plc.positioning.devices import (
    CHANNEL_STRIDE,
    CHANNELS,
    D_CURRENT,
    M_ACTIVE,
    M_BUSY,
    M_CLEAR_ENABLE,
    M_FORWARD_LIMIT,
    M_REVERSE_LIMIT,
    M_STOP,
    M_ZERO_REVERSE,
    MAX_FREQ_HZ,
    MAX_TARGET_PLS,
    MIN_FREQ_HZ,
    PLSV_MAX_SPEED_HZ,
    PLSY_MIN_FREQ_HZ,
    POSITIONING_DEFAULT_WORDS,
    d_block,
    m_block,
    read_ramp,
)
from emulator.plc.positioning.state import (
    ABNORMAL_BY_DIR,
    ABNORMAL_RESULT,
    COMPLETE_BY_DIR,
    NO_RESULT,
    RUNNING_BY_DIR,
    Channel,
    ClearSignals,
    Job,
    KeyState,
    Outcome,
    channel_snapshot,
    channels_restore,
)
from emulator.plc.positioning.variable_speed import (
    VariableSpeed,
    step_variable_speed,
    variable_speed_start,
)
from emulator.plc.positioning.zero_return import (
    Phase,
    ZeroReturn,
    start_zero_return,
    step_zero_return,
    zero_return_setup,
)
from emulator.profile import Ramp, pulse_line
from emulator.signals import IDLE, ZERO_STOP, ZERO_STOP_CLEAR, LineSignal

__all__ = ["PulseOutputs"]

_DRIVE = frozenset({"DRVI", "DDRVI", "DRVA", "DDRVA"})
_PLSY = frozenset({"PLSY", "DPLSY"})
_PLSV = frozenset({"PLSV", "DPLSV"})

_RUNNING = Outcome.RUNNING
_COMPLETE = Outcome.COMPLETE
_ABNORMAL_END = Outcome.ABNORMAL
_PLSY_JOB = Job.PLSY
_ZERO_RETURN = Job.ZERO_RETURN
_DRIVE_JOB = Job.DRIVE
_PLSV_JOB = Job.VARIABLE_SPEED

_IDLE3 = (IDLE, IDLE, IDLE)
_CHANNEL_NUMBERS = frozenset(range(CHANNELS))
_M_BASES = tuple(m_block(n) for n in range(CHANNELS))  # M8340, M8350, M8360
_D_BASES = tuple(d_block(n) + D_CURRENT for n in range(CHANNELS))  # D8340, D8350, D8360


class PulseOutputs:
    """The `PositioningPort` of the FX3U: three pulse generators and their special devices.

    It keeps the port rule: an instruction whose drive contact stays OFF gets `NO_RESULT` and
    changes nothing (its `KeyState` stays as the previous OFF call left it), so the CPU skips
    such calls by the bit it keeps in its scan state."""

    def __init__(self, memory: DeviceMemory) -> None:
        self._memory = memory
        self._m = memory.m  # (DeviceMemory changes its tables in place, never replaces them)
        self._d = memory.d
        self._channels = [Channel() for _ in range(CHANNELS)]
        self._keys: dict[int, KeyState] = {}
        self._any_pulsing = False
        # Channels (bit n = Y00n) an instruction started in this scan, for the cell's sign
        # lines: their first interval's pulses left before END, while the sign output still
        # showed the previous scan's image (docs/positioning.md "When pulses start").
        self.started = 0
        self._clear = ClearSignals(memory.y)
        self._zero_wired: list[DeviceRef | None] = [None] * CHANNELS

    def wire_zero_signal(self, n: int, device: DeviceRef) -> None:
        """`device` (an X input) carries the Z phase of the drive that Y00n pulses: a DSZR on
        Y00n whose zero-phase operand is `device` then stops inside the interval, at that
        drive's Z phase (an interrupt input, docs/hardware.md#positioning-instructions; the
        line's zero_stop). Unwired, the zero input is the X image's, read once a scan."""
        self._zero_wired[n] = device

    # ---- power ----
    def init_defaults(self) -> None:
        """Write the power-on defaults of D8340-D8369 and clear the M8340-M8369 flags."""
        mem = self._memory
        for reg, word in POSITIONING_DEFAULT_WORDS.items():
            mem.d[reg] = word
        for db, mb in zip(_D_BASES, _M_BASES, strict=True):
            mem.set_s32("D", db, 0)
            mem.m[mb : mb + CHANNEL_STRIDE] = bytes(CHANNEL_STRIDE)

    def power_off(self) -> None:
        """Everything stops; the current values (general special D) are lost."""
        self._channels = [Channel() for _ in range(CHANNELS)]
        self._keys.clear()
        self._any_pulsing = False
        self.started = 0
        self._clear = ClearSignals(self._memory.y)
        d, m = self._d, self._m
        for db, mb in zip(_D_BASES, _M_BASES, strict=True):
            d[db] = d[db + 1] = 0
            m[mb + M_BUSY] = m[mb + M_ACTIVE] = 0

    # ---- the CPU's side ----
    def execute(self, key: int, request: PositioningRequest, energized: bool) -> PositioningResult:
        """One positioning instruction, one scan (see `PositioningPort`)."""
        # (every energized instruction, every scan: a running move is answered first)
        n = request.channel
        if n not in _CHANNEL_NUMBERS:
            raise DeviceError(f"{request.instruction}: pulse output Y{n:03o} is not Y000-Y002")
        try:
            rec = self._keys[key]
        except KeyError:
            rec = self._keys[key] = KeyState()
        was = rec.energized
        rec.energized = energized
        ch = self._channels[n]
        if not energized:
            rec.abnormal = False
            if was and ch.owner == key:
                self._release(n, ch)
            return NO_RESULT
        if not was:
            rec.abnormal = False
            # A channel in use (pulsing, or held by a finished instruction whose contact is
            # still ON) refuses the start; the edge is consumed (R: a fresh rising edge after
            # the channel is free is needed; docs/hardware.md#positioning-instructions).
            if not ch.in_use:
                self._start(key, request, ch, rec)
        if rec.abnormal:
            return ABNORMAL_RESULT
        if ch.owner != key:
            return NO_RESULT
        outcome = ch.outcome
        if outcome is _RUNNING:
            vs = ch.variable_speed
            if vs is None or request.frequency_hz == vs.target_hz:
                return RUNNING_BY_DIR[ch.forward if ch.reports_direction else None]
            self._steer(n, ch, vs, request.frequency_hz)
            outcome = ch.outcome
        direction = ch.forward if ch.reports_direction else None
        if outcome is _COMPLETE:
            return COMPLETE_BY_DIR[direction]
        if outcome is _ABNORMAL_END:
            return ABNORMAL_BY_DIR[direction]
        return RUNNING_BY_DIR[direction]

    def _start(self, key: int, req: PositioningRequest, ch: Channel, rec: KeyState) -> None:
        n = req.channel
        m = self._memory.m
        mb = _M_BASES[n]
        kind = req.instruction
        if kind not in _PLSY and kind not in _DRIVE and kind not in _PLSV and kind != "DSZR":
            raise StateError(f"{kind!r} is not a positioning instruction")
        if m[mb + M_STOP]:  # R: no start while the stop command is ON
            rec.abnormal = True
            return
        if kind in _PLSV:
            ok, ramp = variable_speed_start(self._memory, n, req.frequency_hz)
            rec.abnormal = not ok
            if ok:  # speed 0: active, no pulses, direction operand left until a speed is set
                hz = req.frequency_hz
                self._claim(n, ch, key, _PLSV_JOB, ramp, forward=hz > 0, reports=hz != 0)
                ch.variable_speed = VariableSpeed(target_hz=hz)
            return
        if kind in _PLSY:
            if not PLSY_MIN_FREQ_HZ <= req.frequency_hz <= MAX_FREQ_HZ or req.pulses < 0:
                rec.abnormal = True
                return
            self._claim(n, ch, key, _PLSY_JOB, None, forward=True, reports=False)
            ch.variable_speed = VariableSpeed(target_hz=req.frequency_hz)  # followed (R)
            if req.pulses == 0:  # run until stopped (R; the paper relies on it)
                ch.profile.start_run(req.frequency_hz, None)
            else:
                ch.profile.start_move(req.pulses, req.frequency_hz, None)
            return
        ramp = read_ramp(self._memory, n)
        if ramp is None:
            rec.abnormal = True
            return
        if kind == "DSZR":
            zr = zero_return_setup(self._memory, req)
            if zr is None:
                rec.abnormal = True
                return
            self._claim(n, ch, key, Job.ZERO_RETURN, ramp, forward=True, reports=True)
            ch.zero_return = zr
            ch.forward = start_zero_return(zr, ch.profile, ramp, self._memory, mb)
            return
        if not MIN_FREQ_HZ <= req.frequency_hz <= MAX_FREQ_HZ or abs(req.pulses) > MAX_TARGET_PLS:
            rec.abnormal = True
            return
        distance = req.pulses
        if kind in ("DRVA", "DDRVA"):
            distance = req.pulses - self.current_value(n)
        forward = distance > 0
        if distance != 0 and m[mb + (M_FORWARD_LIMIT if forward else M_REVERSE_LIMIT)]:
            rec.abnormal = True  # R: no start toward a limit that is already ON
            return
        self._claim(n, ch, key, Job.DRIVE, ramp, forward=forward, reports=distance != 0)
        if distance == 0:  # zero distance completes at once
            ch.outcome = _COMPLETE
            self._update_flags(n, ch)
            return
        ch.profile.start_move(abs(distance), req.frequency_hz, ramp)

    def _steer(self, n: int, ch: Channel, vs: VariableSpeed, speed_hz: int) -> None:
        """A new PLSV speed or PLSY frequency operand while running: taken at the next
        `advance` (PLSY: at once, no ramp, its pulse count as taken at the start; R)."""
        if ch.job is _PLSY_JOB:
            if not PLSY_MIN_FREQ_HZ <= speed_hz <= MAX_FREQ_HZ:  # R: stop at once, M8329
                ch.outcome = _ABNORMAL_END
                ch.profile.stop_now()
                self._update_flags(n, ch)
                return
            vs.target_hz = speed_hz
            ch.profile.change_speed(speed_hz, None)
            return
        if abs(speed_hz) > PLSV_MAX_SPEED_HZ:  # R: stop (decelerating if ramped), M8329
            ch.outcome = _ABNORMAL_END
            ch.profile.decelerate_stop(ch.ramp)
            self._update_flags(n, ch)
            return
        vs.target_hz = speed_hz

    def _claim(
        self,
        n: int,
        ch: Channel,
        key: int,
        job: Job,
        ramp: Ramp | None,
        *,
        forward: bool,
        reports: bool,
    ) -> None:
        ch.owner = key
        ch.job = job
        ch.outcome = _RUNNING
        ch.forward = forward
        ch.reports_direction = reports
        ch.ramp = ramp
        ch.zero_return = None
        ch.variable_speed = None
        self.started |= 1 << n
        self._update_flags(n, ch)

    def _release(self, n: int, ch: Channel) -> None:
        """The owner's drive contact OFF: the output is free again (R); a running instruction
        decelerates to a stop (PLSY, PLSV without M8338: stops at once)."""
        ch.owner = None
        if ch.outcome is _RUNNING:
            ch.outcome = Outcome.RELEASED
            ch.zero_return = None
            ch.profile.decelerate_stop(ch.ramp)
        self._update_flags(n, ch)

    # ---- the cell's side ----
    def advance(self, dt_ns: int) -> tuple[LineSignal, LineSignal, LineSignal]:
        """Pulses on Y000, Y001, Y002 over the next `dt_ns` (a pulse line rests OFF). Clears
        `started`: read it first."""
        self.started = 0
        if self._clear.active:
            self._clear.count_down(dt_ns)
        if not self._any_pulsing:
            return _IDLE3
        c0, c1, c2 = self._channels
        # (pulsing spelled out: this runs 1000 times per simulated second)
        out = (
            self._advance_channel(0, c0, dt_ns)
            if c0.outcome is _RUNNING or c0.profile.busy
            else IDLE,
            self._advance_channel(1, c1, dt_ns)
            if c1.outcome is _RUNNING or c1.profile.busy
            else IDLE,
            self._advance_channel(2, c2, dt_ns)
            if c2.outcome is _RUNNING or c2.profile.busy
            else IDLE,
        )
        return out

    def _advance_channel(self, n: int, ch: Channel, dt_ns: int) -> LineSignal:
        # (every busy channel, every scan: a running DRIVE, the usual case, is tested first)
        m = self._m
        mb = _M_BASES[n]
        profile = ch.profile
        if m[mb + M_STOP]:  # M8349: immediate stop, no ramp; an abnormal end (R)
            profile.stop_now()
            if ch.outcome is _RUNNING:
                ch.outcome = _ABNORMAL_END
            ch.zero_return = None
        elif ch.outcome is _RUNNING:
            job = ch.job
            if job is _DRIVE_JOB:
                if m[mb + (M_FORWARD_LIMIT if ch.forward else M_REVERSE_LIMIT)]:
                    profile.decelerate_stop(ch.ramp)  # limit: decelerate-stop, M8329 (R)
                    ch.outcome = _ABNORMAL_END
            elif job is _ZERO_RETURN:
                self._step_zero_return(n, ch, mb)
            elif job is _PLSV_JOB:
                vs = ch.variable_speed
                assert vs is not None
                direction = ch.forward if ch.reports_direction else None
                turn = step_variable_speed(vs, profile, ch.ramp, direction, self._memory, mb)
                if turn is not None:
                    ch.forward = turn
                    ch.reports_direction = True
                if vs.failed:
                    ch.outcome = _ABNORMAL_END
        pulses = profile.advance(dt_ns)
        if pulses:  # the current value, 32 bits in two words: the high one only on a carry
            d = self._d
            db = _D_BASES[n]
            low = d[db] + pulses if ch.forward else d[db] - pulses
            if not low >> 16:  # still 0..0xFFFF: no carry, no borrow
                d[db] = low
            else:
                value = (low + (d[db + 1] << 16)) & 0xFFFFFFFF
                d[db] = value & 0xFFFF
                d[db + 1] = value >> 16
        if not profile.busy:
            if ch.outcome is _RUNNING and (ch.job is _DRIVE_JOB or ch.job is _PLSY_JOB):
                ch.outcome = _COMPLETE  # the last pulse of the move: normal end
            if ch.outcome is not _RUNNING:
                self._update_flags(n, ch)
        zr = ch.zero_return
        if zr is not None and zr.phase is Phase.ARMED and ch.outcome is _RUNNING:
            return self._zero_stop_line(n, zr, pulses, mb)
        return pulse_line(pulses)

    def _zero_stop_line(self, n: int, zr: ZeroReturn, pulses: int, mb: int) -> LineSignal:
        """An armed DSZR's interval: its pulses stop at the zero signal inside the interval
        when that signal is the receiving drive's Z phase (wire_zero_signal) read as wired
        (M8346 OFF); the clear signal with it when M8341 is ON."""
        wired = self._zero_wired[n]
        m = self._m
        if (
            wired is None
            or (wired.kind, wired.index) != (zr.zero_table, zr.zero_index)
            or m[mb + M_ZERO_REVERSE]
        ):
            return pulse_line(pulses)
        return LineSignal(pulses, False, ZERO_STOP_CLEAR if m[mb + M_CLEAR_ENABLE] else ZERO_STOP)

    def _step_zero_return(self, n: int, ch: Channel, mb: int) -> None:
        """One scan of a running DSZR (before its pulses)."""
        assert ch.zero_return is not None and ch.ramp is not None
        result = step_zero_return(ch.zero_return, ch.profile, ch.ramp, self._memory, mb)
        if result is not None:
            ch.forward = result
        phase = ch.zero_return.phase
        if phase is Phase.DONE:
            ch.outcome = _COMPLETE
            # current value cleared (docs/hardware.md#positioning-instructions DSZR)
            self._set_current_value(n, 0)
            if self._memory.m[mb + M_CLEAR_ENABLE]:  # M8341: the clear signal clears the droop
                self._clear.start(n)
        elif phase is Phase.FAILED:
            ch.outcome = _ABNORMAL_END

    def _update_flags(self, n: int, ch: Channel) -> None:
        """M8340 (pulsing) and M8348 (in use, also held after the end; not for PLSY) from the
        channel's state, after it changed."""
        mb = _M_BASES[n]
        m = self._memory.m
        m[mb + M_BUSY] = ch.pulsing
        m[mb + M_ACTIVE] = ch.in_use and ch.job is not _PLSY_JOB
        self._any_pulsing = any(c.pulsing for c in self._channels)

    # ---- observation ----
    def current_value(self, n: int) -> int:
        """Channel n's current value register, pulses (D8341,D8340 for Y000)."""
        return self._memory.get_s32("D", d_block(n) + D_CURRENT)

    def _set_current_value(self, n: int, value: int) -> None:
        self._memory.set_s32("D", _D_BASES[n], value)

    # ---- snapshot ----
    def snapshot(self) -> dict[str, Any]:
        return {
            "channels": [channel_snapshot(c) for c in self._channels],
            "keys": [[k, r.energized, r.abnormal] for k, r in self._keys.items()],
            "clear_ns": list(self._clear.left_ns),
        }

    def restore(self, snap: dict[str, Any]) -> None:
        channels, keys = channels_restore(snap)
        self._channels = channels
        self._keys = keys
        clear_ns = [int(v) for v in snap.get("clear_ns", [0] * CHANNELS)]
        self._clear = ClearSignals(self._memory.y, clear_ns)
        self._any_pulsing = any(c.pulsing for c in channels)
        self.started = 0
