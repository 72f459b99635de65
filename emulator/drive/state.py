"""MR-J4-A state: the state machine (its table, and DriveStateMachine, MRJ4A's base class that
fires it), the input terminals, the running core that snapshot() saves (and its conversion to
and from plain data), and the monitor items.

The transitions are data (docs/drive.md "State machine" shows the same table); DriveStateMachine
(MRJ4A's base) fires events through it, so an event absent from the table raises StateError.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from enum import Enum
from typing import Any

from cellspec.errors import StateError
from emulator.drive.params import AL_COMMAND_FREQUENCY, AL_ENCODER, DriveParams


@dataclass(frozen=True, slots=True)
class DriveMonitor:
    """The status display items (HW "monitor items"), in the drive's display sense (command
    sense). Feedback and droop in encoder pulses, command in command pulses; cumulative
    counts since power-on."""

    cumulative_feedback_pls: int
    cumulative_command_pls: int
    droop_pls: int
    command_pulse_frequency_kpps: float
    motor_speed_rpm: float
    position_within_rev_pls: int


class DriveState(Enum):
    OFF = "off"
    READY = "ready"  # powered, servo off
    SERVO_ON = "servo-on"
    FORCED_STOP = "forced-stop"  # EM2 open
    ALARM = "alarm"


class DriveEvent(Enum):
    POWER_ON = "power-on"
    POWER_OFF = "power-off"
    SERVO_ON = "servo-on"
    SERVO_OFF = "servo-off"
    EM2_OPEN = "em2-open"
    EM2_CLOSE = "em2-close"
    ALARM = "alarm"
    RESET = "reset"


_S, _E = DriveState, DriveEvent
# The state machine (docs/drive.md shows this table). Anything absent raises StateError.
TRANSITIONS: dict[tuple[DriveState, DriveEvent], DriveState] = {
    (_S.OFF, _E.POWER_ON): _S.READY,
    (_S.READY, _E.SERVO_ON): _S.SERVO_ON,
    (_S.READY, _E.EM2_OPEN): _S.FORCED_STOP,
    (_S.READY, _E.POWER_OFF): _S.OFF,
    (_S.READY, _E.ALARM): _S.ALARM,  # injected faults only (raise_alarm, set_encoder_error)
    (_S.SERVO_ON, _E.SERVO_OFF): _S.READY,
    (_S.SERVO_ON, _E.EM2_OPEN): _S.FORCED_STOP,
    (_S.SERVO_ON, _E.ALARM): _S.ALARM,
    (_S.SERVO_ON, _E.POWER_OFF): _S.OFF,
    (_S.FORCED_STOP, _E.EM2_CLOSE): _S.READY,
    (_S.FORCED_STOP, _E.POWER_OFF): _S.OFF,
    (_S.FORCED_STOP, _E.ALARM): _S.ALARM,  # injected faults only
    (_S.ALARM, _E.RESET): _S.READY,
    (_S.ALARM, _E.POWER_OFF): _S.OFF,
}


@dataclass(slots=True)
class DriveInputs:
    """The input terminals (EM2, LSP, LSN are normally closed: True = closed = OK)."""

    son: bool = False
    lsp: bool = True
    lsn: bool = True
    em2: bool = True
    res: bool = False
    cr: bool = False


@dataclass(slots=True)
class DriveCore:
    """Everything that changes as the drive runs; plain data for snapshot()."""

    state: DriveState = DriveState.READY
    alarm: int | None = None
    position_f: float = 0.0  # shaft position, encoder pulses (continuous, shaft sense)
    speed_enc_s: float = 0.0  # shaft speed at the end of the last interval
    cmd_base_enc: int = 0  # command = cmd_base_enc + cmd_num // CDV (shaft sense)
    cmd_num: int = 0  # command pulses since the base × CMX (exact, signed)
    cum_command_pls: int = 0  # since power-on, command sense
    feedback_origin_enc: int = 0  # position_enc at power-on (cumulative feedback = 0 there)
    pp_level: bool = False  # rest levels seen at the end of the last interval
    np_level: bool = False
    last_net_pls: int = 0  # command pulses accepted in the last interval (command sense)
    last_dt_ns: int = 1
    over_frequency: bool = False  # last interval's line frequency beyond the limit
    op: bool = False
    blocked: bool = False  # fault: shaft locked (a crash into a hard stop)
    son_wait_ns: int = 0  # READY with SON on for this long: RD at RD_DELAY_NS (docs/drive.md)
    lost_command_pls: int = 0  # command pulses received powered with RD off (not followed)


def snapshot_data(
    name: str, params: DriveParams, inputs: DriveInputs, core: DriveCore
) -> dict[str, Any]:
    """A drive's state as plain data (JSON-friendly): what MRJ4A.snapshot() returns."""
    core_data = asdict(core)
    core_data["state"] = core.state.value
    return {"name": name, "params": asdict(params), "inputs": asdict(inputs), "core": core_data}


def parse_snapshot(data: dict[str, Any]) -> tuple[DriveParams, DriveInputs, DriveCore]:
    """The parts of a snapshot_data() dict, rebuilt and validated. Raises KeyError, TypeError
    or ValueError (ParameterError for a bad parameter) if it is malformed; builds new objects
    only, so a caller that catches them has nothing to undo."""
    params = DriveParams(**data["params"])
    inputs = DriveInputs(**data["inputs"])
    core_data = dict(data["core"])
    core_data["state"] = DriveState(core_data["state"])
    core = DriveCore(**core_data)
    names = {f.name for f in fields(DriveCore)}
    if set(data["core"]) != names:
        raise KeyError(sorted(set(data["core"]) ^ names))
    return params, inputs, core


class DriveStateMachine:
    """The level- and edge-driven part of MRJ4A (its base class): input terminals, servo on/off,
    EM2, alarms, reset and control power (fired through TRANSITIONS), place_shaft, the blocked
    fault, and the command step at an open stroke end (the rare case of advance()). Kept apart
    from the per-interval integration in mrj4a.py, which it shares `_s`, `_in`, `name` and
    `_dir` (set by MRJ4A._derive) with.

    MRJ4A.advance() keeps two caches here: `_out`, the outputs() tuple (None: work it out),
    and `_rest`, the same tuple object while the shaft is servo-locked at rest (so `_out is
    _rest` says "at rest, nothing written since"). Every method that writes the core, the
    inputs or the parameters (other than advance) calls _written()."""

    name: str
    _s: DriveCore
    _in: DriveInputs
    _out: tuple[bool, bool, bool, bool] | None
    _rest: object = object()  # never an outputs() tuple until advance() finds it at rest
    _dir: int
    _encoder_error = False  # fault condition, not drive state (snapshot() leaves it out)

    def _written(self) -> None:
        """Something other than advance() writes the drive: drop advance()'s caches."""
        self._out = None

    def _tag(self) -> str:
        return f"drive {self.name}: " if self.name else ""

    @property
    def state(self) -> DriveState:
        return self._s.state

    def _fire(self, event: DriveEvent) -> None:
        self._written()
        nxt = TRANSITIONS.get((self._s.state, event))
        if nxt is None:
            raise StateError(
                f"{self._tag()}event {event.value} not allowed in {self._s.state.value}"
            )
        if nxt is not _S.SERVO_ON:
            self._follow_feedback()
        self._s.state = nxt
        self._s.son_wait_ns = 0  # a READY reached now waits its whole RD delay

    def _settle(self) -> None:
        """Apply the level-driven transitions the inputs call for (EM2, SON off). SON on in
        READY turns the servo on only after RD_DELAY_NS of intervals (MRJ4A.advance)."""
        s, i = self._s, self._in
        if s.state in (_S.READY, _S.SERVO_ON) and not i.em2:
            self._fire(_E.EM2_OPEN)
        elif s.state is _S.FORCED_STOP and i.em2:
            self._fire(_E.EM2_CLOSE)
        if s.state is _S.SERVO_ON and not i.son:
            self._fire(_E.SERVO_OFF)
        elif s.state is _S.READY and not i.son:
            s.son_wait_ns = 0  # READY with SON on: advance() counts the RD delay (_base_on)

    def _base_on(self) -> None:
        """The RD delay after SON has passed (advance() calls this): base circuit on, RD on."""
        self._follow_feedback()  # servo-on locks the shaft where it is: droop 0
        self._fire(_E.SERVO_ON)

    def _follow_feedback(self) -> None:
        """Servo off (or CR): the command follows the feedback and the droop is cleared."""
        self._written()
        s = self._s
        s.cmd_base_enc = math.floor(s.position_f + 0.5)
        s.cmd_num = 0

    def _raise_alarm(self, code: int) -> None:
        self._fire(_E.ALARM)
        self._s.alarm = code

    def set_inputs(
        self,
        *,
        son: bool,
        lsp: bool = True,
        lsn: bool = True,
        em2: bool = True,
        res: bool = False,
        cr: bool = False,
    ) -> None:
        """Input terminals for the coming interval. RES and CR act on their rising edge."""
        self._written()
        i = self._in
        res_edge, cr_edge = res and not i.res, cr and not i.cr
        i.son, i.lsp, i.lsn, i.em2, i.res, i.cr = son, lsp, lsn, em2, res, cr
        if self._s.state is _S.OFF:
            return
        if res_edge and self._s.state is _S.ALARM:
            self._try_reset()
        if cr_edge:
            self._follow_feedback()
        self._settle()

    def reset(self) -> bool:
        """Clear the alarm if its cause is gone (True); StateError if there is no alarm."""
        if self._s.state is not _S.ALARM:
            raise StateError(f"{self._tag()}reset: no alarm (state {self._s.state.value})")
        cleared = self._try_reset()
        self._settle()
        return cleared

    def _try_reset(self) -> bool:
        s = self._s
        if s.alarm == AL_COMMAND_FREQUENCY and s.over_frequency:
            return False  # the input is still too fast
        if self._encoder_error:
            s.alarm = AL_ENCODER  # the encoder still does not answer: that alarm stays
            return False
        self._fire(_E.RESET)
        s.alarm = None
        return True

    def power_off(self) -> None:
        """Control power off: servo state lost, outputs off; the shaft keeps its position."""
        self._fire(_E.POWER_OFF)
        self._s.alarm = None

    def power_on(self) -> None:
        """Control power on: counters start at 0; SON etc. take effect from the inputs."""
        self._fire(_E.POWER_ON)
        s = self._s
        s.cum_command_pls = 0
        s.feedback_origin_enc = math.floor(s.position_f + 0.5)
        self._settle()
        if self._encoder_error:
            self._raise_alarm(AL_ENCODER)

    # ---- injected faults (protocols/faults.py lists them; not part of snapshot()) --------
    def raise_alarm(self, code: int) -> None:
        """Fault: the drive detects alarm `code` now (any powered state; the first alarm is
        kept, as the display shows it). RES clears it: its cause is gone at once."""
        if self._s.state is _S.OFF:
            raise StateError(f"{self._tag()}raise_alarm: the drive is not powered")
        if self._s.state is not _S.ALARM:
            self._raise_alarm(code)

    def set_encoder_error(self, on: bool) -> None:
        """Fault: the encoder stops answering (on) or answers again. While the fault is on
        the drive is in AL.20 (raised at once, and again after power-on) and RES cannot clear it;
        the motor coasts to a stop as with any alarm."""
        self._encoder_error = on
        if on and self._s.state not in (_S.OFF, _S.ALARM):
            self._raise_alarm(AL_ENCODER)

    def place_shaft(self, position_enc: int) -> None:
        """Put the motor shaft at `position_enc` (where the machine stood when the cell was
        built). Only with the servo off: a servo-on drive would see it as a jump."""
        s = self._s
        if s.state is _S.SERVO_ON:
            raise StateError(f"{self._tag()}place_shaft: the servo is on")
        self._written()
        s.position_f = float(position_enc)
        s.speed_enc_s = 0.0
        s.cmd_base_enc = position_enc
        s.cmd_num = 0
        s.feedback_origin_enc = position_enc

    def set_blocked(self, blocked: bool) -> None:
        """Fault: lock the shaft (a crash into a hard stop); the droop then grows to AL.52."""
        self._written()
        self._s.blocked = blocked

    def _stroke_end_droop(self, c0: int, c1: int, e0: float, p0: float) -> tuple[int, int, float]:
        """advance()'s command step with LSP or LSN open, after the count was taken (pulses
        toward the open end were not counted): a droop toward the open end is dropped (sudden
        stop, HW LSP/LSN). Returns (c0, c1, e0) as they stand."""
        i, d = self._in, self._dir
        if (not i.lsp and d * e0 > 0) or (not i.lsn and d * e0 < 0):
            self._follow_feedback()  # sudden stop at a stroke end: droop dropped
            c0 = c1 = self._s.cmd_base_enc
            e0 = c0 - p0
        return c0, c1, e0
