"""State of one FX3U pulse output (Y000-Y002) as plain data, and its snapshot form.

`emulator.plc.positioning.outputs` decides what happens to a channel; this file only says what a
channel is, so the state can be printed, compared, saved and restored on its own. Also here:
an instruction's own state (`KeyState`), the DSZR clear signals (`ClearSignals`) and the
prebuilt results `PulseOutputs.execute` answers with.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from cellspec.errors import StateError
from emulator.plc.ports import PositioningResult
from emulator.plc.positioning.devices import CHANNELS, CLEAR_PULSE_NS, CLEAR_Y_BASE
from emulator.plc.positioning.variable_speed import VariableSpeed
from emulator.plc.positioning.zero_return import ZeroReturn
from emulator.profile import PulseProfile, Ramp


class Job(Enum):
    NONE = "none"
    PLSY = "plsy"
    DRIVE = "drive"
    ZERO_RETURN = "zero_return"
    VARIABLE_SPEED = "variable_speed"  # PLSV / DPLSV


class Outcome(Enum):
    IDLE = "idle"
    RUNNING = "running"
    COMPLETE = "complete"  # normal end: M8029
    ABNORMAL = "abnormal"  # limit, stop command, bad operand: M8329
    RELEASED = "released"  # drive contact went OFF: neither flag


@dataclass(slots=True)
class Channel:
    """One output's state. `forward` is the present direction (True = current value up).

    `owner` is the key of the instruction holding the output: from its start until its drive
    contact goes OFF, also after it finished (docs/hardware.md#positioning-instructions,
    output occupancy). `variable_speed` is PLSV's steering, and for PLSY the frequency it
    runs at (PLSY follows its operand too)."""

    profile: PulseProfile = field(default_factory=PulseProfile)
    owner: int | None = None
    job: Job = Job.NONE
    outcome: Outcome = Outcome.IDLE
    forward: bool = True
    reports_direction: bool = False
    ramp: Ramp | None = None
    zero_return: ZeroReturn | None = None
    variable_speed: VariableSpeed | None = None

    @property
    def pulsing(self) -> bool:
        """M8340: from the start until the pulses stop."""
        return self.outcome is Outcome.RUNNING or self.profile.busy

    @property
    def in_use(self) -> bool:
        """Pulsing, or held by a finished instruction whose contact is still ON: no start."""
        return self.owner is not None or self.profile.busy


NO_RESULT = PositioningResult()
ABNORMAL_RESULT = PositioningResult(abnormal=True)
# the results of an owning instruction, by direction operand (None = left): built once, as
# execute() answers one of these for every energized instruction every scan
RUNNING_BY_DIR = {d: PositioningResult(direction=d) for d in (None, True, False)}
COMPLETE_BY_DIR = {d: PositioningResult(complete=True, direction=d) for d in (None, True, False)}
ABNORMAL_BY_DIR = {d: PositioningResult(abnormal=True, direction=d) for d in (None, True, False)}


@dataclass(slots=True)
class KeyState:
    """One positioning instruction (by its key): its drive contact on the last call."""

    energized: bool = False
    abnormal: bool = False  # refused at its start: M8329 while the contact stays ON


class ClearSignals:
    """The DSZR clear signals, Y004-Y006 to the drives' CR inputs: each ON for CLEAR_PULSE_NS
    after a zero return ends with M8341 ON. `active` is any(left_ns), kept up to date because
    `PulseOutputs.advance` asks every scan."""

    __slots__ = ("_y", "active", "left_ns")

    def __init__(self, y: bytearray, left_ns: list[int] | None = None) -> None:
        self._y = y  # the Y bit table (DeviceMemory changes it in place, never replaces it)
        self.left_ns = [0] * CHANNELS if left_ns is None else left_ns
        self.active = any(self.left_ns)

    def start(self, n: int) -> None:
        self.left_ns[n] = CLEAR_PULSE_NS
        self.active = True
        self._y[CLEAR_Y_BASE + n] = 1

    def count_down(self, dt_ns: int) -> None:
        left_ns = self.left_ns
        for n, left in enumerate(left_ns):
            if left:
                left = max(0, left - dt_ns)
                left_ns[n] = left
                if not left:
                    self._y[CLEAR_Y_BASE + n] = 0
        self.active = any(left_ns)


def channel_snapshot(c: Channel) -> dict[str, Any]:
    ramp = c.ramp
    return {
        "profile": c.profile.snapshot(),
        "owner": c.owner,
        "job": c.job.value,
        "outcome": c.outcome.value,
        "forward": c.forward,
        "reports_direction": c.reports_direction,
        "ramp": None
        if ramp is None
        else [ramp.bias_hz, ramp.max_hz, ramp.accel_time_ms, ramp.decel_time_ms],
        "zero_return": None if c.zero_return is None else c.zero_return.snapshot(),
        "variable_speed": None if c.variable_speed is None else c.variable_speed.snapshot(),
    }


def channel_restore(s: dict[str, Any]) -> Channel:
    """Inverse of `channel_snapshot`; raises KeyError/TypeError/ValueError on a bad snapshot."""
    profile = PulseProfile()
    profile.restore(s["profile"])
    # "variable_speed" is absent from snapshots taken before PLSV was modelled.
    vs = s.get("variable_speed")
    return Channel(
        profile=profile,
        owner=None if s["owner"] is None else int(s["owner"]),
        job=Job(s["job"]),
        outcome=Outcome(s["outcome"]),
        forward=bool(s["forward"]),
        reports_direction=bool(s["reports_direction"]),
        ramp=None if s["ramp"] is None else Ramp(*(int(v) for v in s["ramp"])),
        zero_return=None
        if s["zero_return"] is None
        else ZeroReturn.from_snapshot(s["zero_return"]),
        variable_speed=None if vs is None else VariableSpeed.from_snapshot(vs),
    )


def channels_restore(snap: dict[str, Any]) -> tuple[list[Channel], dict[int, KeyState]]:
    """The channels and the instructions' states of a `PulseOutputs.snapshot()`; raises
    StateError naming what does not fit."""
    try:
        channels = [channel_restore(c) for c in snap["channels"]]
        keys = {int(k): KeyState(bool(e), bool(a)) for k, e, a in snap["keys"]}
    except (KeyError, TypeError, ValueError) as exc:
        raise StateError(f"positioning snapshot is malformed: {exc!r}") from exc
    if len(channels) != CHANNELS:
        raise StateError(f"positioning snapshot has {len(channels)} channels, not {CHANNELS}")
    for c in channels:  # (snapshots taken before a finished output was held by its owner)
        if c.owner is not None and not (c.owner in keys and keys[c.owner].energized):
            c.owner = None
    return channels, keys
