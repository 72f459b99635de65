"""FX2N-1PG pulse unit: buffer memory, single-speed positioning, zero return, JOG, STOP.

R throughout (docs/hardware.md#fx2n-1pg: no manual page was found; the paper confirms BFM#3 b8).
The CPU
reaches the unit with FROM/TO through `read_bfm` / `write_bfm` (16-bit words, 32-bit values as
two BFMs, low word first); the cell calls `advance` once per interval with the unit's inputs
and passes the returned (FP, RP) lines to the drive. Pulse timing is `emulator.profile`'s, the
same engine as the FX3U outputs.

The BFM numbers, bits, defaults and error codes are data in `emulator.pulse_unit.bfm`.

Modelled subset (anything else is refused with an error code, never silently run):
- units: motor system (#3 b1-b0 = 0) and position multiplier x1 (#3 b5-b4 = 0): addresses in
  pulses, speeds in Hz; #0-#2 (pulse rate, feed rate) are stored only;
- commands (#25): b0 error reset, b1 STOP, b2/b3 limits, b4/b5 JOG (level), b6 zero return,
  b8 absolute/relative, b9 single-speed start; b10-b13 set error code 252;
- STOP always ends the operation (b15 STOP mode 1, "continue remaining distance", is stored
  but not modelled); JOG runs at JOG speed from its rising edge (no single-pulse inching).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from cellspec.devices import s32_from_words, s32_to_words, to_s16
from cellspec.errors import DeviceError, StateError
from emulator.profile import PulseProfile, Ramp, pulse_line
from emulator.pulse_unit.bfm import (
    BFM_COMMAND,
    BFM_COUNT,
    BFM_CREEP_SPEED,
    BFM_CURRENT_ADDRESS,
    BFM_ERROR_CODE,
    BFM_JOG_SPEED,
    BFM_PARAMETERS,
    BFM_SPEED_I,
    BFM_STATUS,
    BFM_TARGET_I,
    BFM_ZERO_POINT_ADDRESS,
    BFM_ZERO_RETURN_SPEED,
    BFM_ZERO_SIGNAL_COUNT,
    C_ERROR_RESET,
    C_FORWARD_LIMIT,
    C_JOG_FORWARD,
    C_JOG_REVERSE,
    C_RELATIVE,
    C_REVERSE_LIMIT,
    C_START,
    C_STOP,
    C_UNSUPPORTED,
    C_ZERO_RETURN,
    DEFAULTS,
    ERR_RANGE,
    ERR_UNSUPPORTED,
    MAX_ADDRESS_PLS,
    MAX_SPEED_HZ,
    MIN_SPEED_HZ,
    MODEL_CODE,
    P_COUNT_AFTER_DOG,
    P_DOG_REVERSE,
    P_PLS_DIR,
    P_ROTATION,
    P_STOP_REVERSE,
    P_ZERO_RETURN_FORWARD,
    READ_ONLY,
    S_ERROR,
    S_FORWARD,
    S_OVERFLOW,
    S_POSITIONING_DONE,
    S_READY,
    S_ZERO_DONE,
    bfm_ramp,
    check_index,
    default_bfm,
    error_code,
)
from emulator.signals import IDLE, ZERO_STOP_CLEAR, LineSignal

# The BFM table moved to emulator.pulse_unit.bfm; these names stay importable from here.
__all__ = ["DEFAULTS", "FX2N1PG", "MODEL_CODE", "Operation", "ZeroPhase", "error_code"]

_DIRECTION_ON = LineSignal(0, True)
# The 1PG's CLR output after a zero return: a 20 ms pulse to the drive's CR input (R).
CLR_PULSE_NS = 20_000_000


def _zero_stop(line: LineSignal) -> LineSignal:
    return LineSignal(line.pulses, line.level, ZERO_STOP_CLEAR)


class Operation(Enum):
    NONE = "none"
    POSITIONING = "positioning"
    ZERO_RETURN = "zero_return"
    JOG_FORWARD = "jog_forward"
    JOG_REVERSE = "jog_reverse"


class ZeroPhase(Enum):
    FAST = "fast"  # zero-return speed, looking for the DOG
    AWAIT_COUNT = "await_count"  # DOG seen, count starts when the DOG turns OFF (#3 b13 = 1)
    COUNTING = "counting"  # counting zero-point signals on PG0


# module constants: Enum member look-ups through the class are slow, advance() runs every scan
_OP_NONE = Operation.NONE
_OP_ZERO_RETURN = Operation.ZERO_RETURN
_REST = (IDLE, IDLE)  # (FP, RP) of a unit at rest, FP/RP format or direction OFF
_REST_DIRECTION_ON = (IDLE, _DIRECTION_ON)  # at rest, PLS/DIR format, direction ON
_BFM_NUMBERS = frozenset(range(BFM_COUNT))


@dataclass(slots=True)
class FX2N1PG:
    """The unit. Construct at power-on; `power_off()` returns it to that state."""

    bfm: list[int] = field(default_factory=default_bfm)
    profile: PulseProfile = field(default_factory=PulseProfile)
    operation: Operation = Operation.NONE
    forward: bool = True  # address direction of the present (or last) motion
    direction_level: bool = False  # RP level in PLS/DIR format: ON = forward (R); OFF at power-on
    ramp: Ramp | None = None
    zero_phase: ZeroPhase = ZeroPhase.FAST
    zero_count: int = 0
    aborted: bool = False  # STOP or a limit ended the present operation
    dog_prev: bool = False
    pg0_prev: bool = False
    clr_left_ns: int = 0  # the CLR output (to the drive's CR) stays ON this much longer
    # The CLR output: ON for CLR_PULSE_NS after a zero return ends (clears the droop). Always
    # clr_left_ns > 0, kept as a plain attribute because the cell reads it every scan.
    clr: bool = field(default=False, init=False, repr=False, compare=False)

    # ---- FROM / TO ----
    # (FROM #28, DFROM #26 and TO #25 run every scan: the common case is a set look-up, and an
    # unchanged command word returns at once)
    def read_bfm(self, index: int) -> int:
        if index in _BFM_NUMBERS:
            return self.bfm[index]
        check_index(index)  # raises
        return self.bfm[index]

    def write_bfm(self, index: int, value: int) -> None:
        if index == BFM_COMMAND and value == self.bfm[BFM_COMMAND]:
            return  # commands act on edges only
        if index not in _BFM_NUMBERS:
            check_index(index)
        if not -0x8000 <= value <= 0xFFFF:
            raise DeviceError(f"FX2N-1PG BFM #{index}: {value} does not fit a 16-bit word")
        if index in READ_ONLY:
            return  # the unit ignores TO to its status, error code and model code (R)
        word = value & 0xFFFF
        if index == BFM_COMMAND:
            previous = self.bfm[BFM_COMMAND]
            self.bfm[BFM_COMMAND] = word
            if word != previous:  # commands act on edges only (TO #25 runs every scan)
                self._command(word & ~previous, previous & ~word)
            return
        self.bfm[index] = word

    def _s32(self, index: int) -> int:
        return s32_from_words(self.bfm[index], self.bfm[index + 1])

    def _set_s32(self, index: int, value: int) -> None:
        self.bfm[index], self.bfm[index + 1] = s32_to_words(value)

    def current_address(self) -> int:
        """#27,#26 as a signed value, pulses."""
        return self._s32(BFM_CURRENT_ADDRESS)

    # ---- #25 commands (act on the bit's rising edge; JOG also on its falling edge) ----
    def _command(self, rising: int, falling: int) -> None:
        if rising & C_ERROR_RESET:
            self.bfm[BFM_STATUS] &= ~S_ERROR & 0xFFFF
            self.bfm[BFM_ERROR_CODE] = 0
        if rising & C_STOP:
            self._abort()
        if falling & C_JOG_FORWARD and self.operation is Operation.JOG_FORWARD:
            self.profile.decelerate_stop(self.ramp)
        if falling & C_JOG_REVERSE and self.operation is Operation.JOG_REVERSE:
            self.profile.decelerate_stop(self.ramp)
        if rising & C_UNSUPPORTED:
            self._error(error_code(BFM_COMMAND, ERR_UNSUPPORTED))
            return
        if rising & C_START:
            self._start(Operation.POSITIONING)
        elif rising & C_ZERO_RETURN:
            self._start(Operation.ZERO_RETURN)
        elif rising & C_JOG_FORWARD:
            self._start(Operation.JOG_FORWARD)
        elif rising & C_JOG_REVERSE:
            self._start(Operation.JOG_REVERSE)

    def _error(self, code: int) -> None:
        self.bfm[BFM_STATUS] |= S_ERROR
        self.bfm[BFM_ERROR_CODE] = code

    def _abort(self) -> None:
        """STOP or a limit: decelerate to a stop; the operation ends without its done flag."""
        if self.operation is not Operation.NONE:
            self.aborted = True
            self.profile.decelerate_stop(self.ramp)
            if not self.profile.busy:
                self._end_operation()

    def _start(self, op: Operation) -> None:
        status = self.bfm[BFM_STATUS]
        # R: a start is refused while busy, while an error is pending, or while STOP is ON.
        if not status & S_READY or status & S_ERROR or self.bfm[BFM_COMMAND] & C_STOP:
            return
        ramp = self._ramp()
        if ramp is None:
            return
        if op is Operation.POSITIONING:
            self._start_positioning(ramp)
        elif op is Operation.ZERO_RETURN:
            speed = self._speed(BFM_ZERO_RETURN_SPEED, wide=True)
            creep = self._speed(BFM_CREEP_SPEED, wide=False)
            count = self.bfm[BFM_ZERO_SIGNAL_COUNT]
            if speed is None or creep is None:
                return
            if count > 0x7FFF:
                self._error(error_code(BFM_ZERO_SIGNAL_COUNT, ERR_RANGE))
                return
            self.bfm[BFM_STATUS] &= ~S_ZERO_DONE & 0xFFFF
            self._begin(op, ramp, self.bfm[BFM_PARAMETERS] & P_ZERO_RETURN_FORWARD != 0)
            self.zero_count = 0
            self.zero_phase = ZeroPhase.FAST
            # The DOG is sampled by advance(); a return that starts on the DOG is handled there.
            self.profile.start_run(speed, ramp)
        else:
            speed = self._speed(BFM_JOG_SPEED, wide=True)
            if speed is None:
                return
            self._begin(op, ramp, op is Operation.JOG_FORWARD)
            self.profile.start_run(speed, ramp)

    def _start_positioning(self, ramp: Ramp) -> None:
        speed = self._speed(BFM_SPEED_I, wide=True)
        if speed is None:
            return
        target = self._s32(BFM_TARGET_I)
        if abs(target) > MAX_ADDRESS_PLS:
            self._error(error_code(BFM_TARGET_I, ERR_RANGE))
            return
        relative = self.bfm[BFM_COMMAND] & C_RELATIVE
        distance = target if relative else target - self.current_address()
        self.bfm[BFM_STATUS] &= ~S_POSITIONING_DONE & 0xFFFF
        if distance == 0:
            self.bfm[BFM_STATUS] |= S_POSITIONING_DONE
            return
        self._begin(Operation.POSITIONING, ramp, distance > 0)
        self.profile.start_move(abs(distance), speed, ramp)

    def _begin(self, op: Operation, ramp: Ramp, forward: bool) -> None:
        self.operation = op
        self.aborted = False
        self.ramp = ramp
        self.forward = forward
        self.direction_level = forward != bool(self.bfm[BFM_PARAMETERS] & P_ROTATION)
        status = self.bfm[BFM_STATUS] & ~(S_READY | S_FORWARD | S_POSITIONING_DONE)
        self.bfm[BFM_STATUS] = status | (S_FORWARD if forward else 0)

    def _end_operation(self) -> None:
        if not self.aborted and self.operation is Operation.POSITIONING:
            self.bfm[BFM_STATUS] |= S_POSITIONING_DONE
        self.operation = Operation.NONE
        self.profile.stop_now()
        self.bfm[BFM_STATUS] |= S_READY

    def _ramp(self) -> Ramp | None:
        ramp = bfm_ramp(self.bfm)
        if isinstance(ramp, int):
            self._error(ramp)
            return None
        return ramp

    def _speed(self, index: int, *, wide: bool) -> int | None:
        speed = self._s32(index) if wide else self.bfm[index]
        if not MIN_SPEED_HZ <= speed <= MAX_SPEED_HZ:
            self._error(error_code(index, ERR_RANGE))
            return None
        return speed

    # ---- time ----
    def advance(
        self, dt_ns: int, *, dog: bool, pg0: bool, stop: bool = False
    ) -> tuple[LineSignal, LineSignal]:
        """(FP, RP) over the next `dt_ns`. dog, pg0 (zero-point signal) and stop (the STOP
        input) are sampled once, at the start of the interval; a rising pg0 counts once."""
        # (every scan: a unit at rest returns a prebuilt pair; a move polls STOP and the limits
        # here and calls out only for the zero-return sequence)
        if self.clr_left_ns:
            self.clr_left_ns = left = max(0, self.clr_left_ns - dt_ns)
            self.clr = left > 0
        op = self.operation
        profile = self.profile
        bfm = self.bfm
        if op is _OP_NONE:
            if not profile.busy:
                self.dog_prev = dog
                self.pg0_prev = pg0
                if self.direction_level and bfm[BFM_PARAMETERS] & P_PLS_DIR:
                    return _REST_DIRECTION_ON
                return _REST
        elif not self.aborted:
            params = bfm[BFM_PARAMETERS]
            limit = C_FORWARD_LIMIT if self.forward else C_REVERSE_LIMIT
            # STOP input (polarity #3 b14), or a limit in the direction of travel (R: no error).
            if stop != ((params & P_STOP_REVERSE) != 0) or bfm[BFM_COMMAND] & limit:
                self._abort()
            elif op is _OP_ZERO_RETURN:
                self._poll_zero_return(dog != ((params & P_DOG_REVERSE) != 0), pg0, params)
        self.dog_prev = dog
        self.pg0_prev = pg0
        pulses = profile.advance(dt_ns)
        if pulses:  # #27,#26 += pulses: #27 (and the overflow test) only on a carry
            low = bfm[BFM_CURRENT_ADDRESS]
            low = low + pulses if self.forward else low - pulses
            if not low >> 16:  # still 0..0xFFFF: no carry, no borrow
                bfm[BFM_CURRENT_ADDRESS] = low
            else:
                self._carry_address(low)
        if not profile.busy and self.operation is not _OP_NONE:
            self._end_operation()
        if bfm[BFM_PARAMETERS] & P_PLS_DIR:  # pulses on FP, direction level on RP
            lines = pulse_line(pulses), _DIRECTION_ON if self.direction_level else IDLE
        elif not pulses:
            lines = _REST
        elif self.direction_level:  # FP/RP: forward pulses on FP, reverse on RP
            lines = pulse_line(pulses), IDLE
        else:
            lines = IDLE, pulse_line(pulses)
        if self.operation is _OP_ZERO_RETURN and self._last_count_due():
            return _zero_stop(lines[0]), _zero_stop(lines[1])
        return lines

    def _last_count_due(self) -> bool:
        """A zero return counting its last PG0 signal: PG0 is counted in hardware, so the
        pulses stop inside the interval at that signal, the CLR output with them (the lines'
        zero_stop, emulator/signals.py)."""
        return (
            self.zero_phase is ZeroPhase.COUNTING
            and not self.aborted
            and self.zero_count + 1 >= self.bfm[BFM_ZERO_SIGNAL_COUNT]
        )

    def _carry_address(self, low: int) -> None:
        """The current address after a move whose new low word `low` left 0..0xFFFF."""
        high = self.bfm[BFM_CURRENT_ADDRESS + 1]
        address = (to_s16(high) << 16) + low
        if not -(1 << 31) <= address < 1 << 31:
            self.bfm[BFM_STATUS] |= S_OVERFLOW  # R: wraps and flags overflow
        self._set_s32(BFM_CURRENT_ADDRESS, address)

    def _poll_zero_return(self, dog: bool, pg0: bool, params: int) -> None:
        """A zero return's DOG (`dog`: logic already applied) and PG0, at an interval's start."""
        ramp = self.ramp
        assert ramp is not None
        target = self.bfm[BFM_ZERO_SIGNAL_COUNT]
        if self.zero_phase is ZeroPhase.FAST:
            if not dog:
                return
            # DOG front end (or already ON at the start): decelerate to creep.
            self.profile.change_speed(self.bfm[BFM_CREEP_SPEED], ramp)
            if params & P_COUNT_AFTER_DOG:
                self.zero_phase = ZeroPhase.AWAIT_COUNT
                return
            self.zero_phase = ZeroPhase.COUNTING
        elif self.zero_phase is ZeroPhase.AWAIT_COUNT:
            if dog:
                return
            self.zero_phase = ZeroPhase.COUNTING
        elif pg0 and not self.pg0_prev:
            self.zero_count += 1
        if self.zero_count >= target:  # stop at once; address <- zero-point address
            self._set_s32(BFM_CURRENT_ADDRESS, self._s32(BFM_ZERO_POINT_ADDRESS))
            self.bfm[BFM_STATUS] |= S_ZERO_DONE
            self.clr_left_ns = CLR_PULSE_NS
            self.clr = True
            self.profile.stop_now()
            self._end_operation()

    # ---- power and snapshot ----
    def power_off(self) -> None:
        """Everything stops; the buffer memory returns to its power-on defaults."""
        fresh = FX2N1PG()
        for name in self.__slots__:
            setattr(self, name, getattr(fresh, name))

    def snapshot(self) -> dict[str, Any]:
        r = self.ramp
        return {
            "bfm": list(self.bfm),
            "profile": self.profile.snapshot(),
            "operation": self.operation.value,
            "forward": self.forward,
            "direction_level": self.direction_level,
            "ramp": None if r is None else [r.bias_hz, r.max_hz, r.accel_time_ms, r.decel_time_ms],
            "zero_phase": self.zero_phase.value,
            "zero_count": self.zero_count,
            "aborted": self.aborted,
            "dog_prev": self.dog_prev,
            "pg0_prev": self.pg0_prev,
            "clr_left_ns": self.clr_left_ns,
        }

    def restore(self, snap: dict[str, Any]) -> None:
        try:
            bfm = [int(v) & 0xFFFF for v in snap["bfm"]]
            if len(bfm) != BFM_COUNT:
                raise ValueError(f"{len(bfm)} BFMs, not {BFM_COUNT}")
            profile = PulseProfile()
            profile.restore(snap["profile"])
            ramp = None if snap["ramp"] is None else Ramp(*(int(v) for v in snap["ramp"]))
            state = (
                Operation(snap["operation"]),
                bool(snap["forward"]),
                bool(snap["direction_level"]),
                ZeroPhase(snap["zero_phase"]),
                int(snap["zero_count"]),
                bool(snap["aborted"]),
                bool(snap["dog_prev"]),
                bool(snap["pg0_prev"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise StateError(f"FX2N-1PG snapshot is malformed: {exc!r}") from exc
        self.bfm, self.profile, self.ramp = bfm, profile, ramp
        self.clr_left_ns = int(snap.get("clr_left_ns", 0))
        self.clr = self.clr_left_ns > 0
        (
            self.operation,
            self.forward,
            self.direction_level,
            self.zero_phase,
            self.zero_count,
            self.aborted,
            self.dog_prev,
            self.pg0_prev,
        ) = state
