"""Each device's face on MQTT, one definition per topic and per fault: the FX3U (`PlcTopics`),
one MR-J4-A (`DriveTopics`), the robot with its switches and gripper (`MechanicsTopics`), and
the faults each of them takes (`DeviceFaults`).

A process publishes the topics of the devices it hosts: the in-process cell all of them
(protocols/cell_telemetry.py), each cabinet service its own (palletizer/service_mqtt.py), so
the cabinet as a whole publishes exactly the tree the single process does, every topic from
the one process that owns its device (docs/services.md#topic-tree). Every payload carries the
virtual time (`virtual_time_ns`) and names its units in its keys. Reading is between scans
(or intervals), so one sample shows one moment.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

from cellspec.errors import StateError
from emulator.cell.faults import LineFaults
from emulator.cell.field import MechanicsStation
from emulator.drive.mrj4a import MRJ4A
from emulator.plc.devices import DeviceMemory
from protocols import contract
from protocols.faults import AXES, FaultError

_STATUS_FLAGS = ("homed", "homing", "moving", "move_done", "in_position", "gripped", "alarm",
                 "estop", "servo_ready")  # fmt: skip
_FLAGS = {f: contract.INDEX[f"st_{f}"] for f in _STATUS_FLAGS}
_ALARM_D = contract.INDEX["alarm_code"]
_BOXES_D = contract.INDEX["boxes_placed"]
_POS_D = contract.INDEX["position_x"]


def alarm_text(code: int | None) -> str | None:
    """An MR-J4 alarm or warning as the display shows it ("AL.52"), None for none."""
    return None if code is None else f"AL.{code:02X}"


class Topics(Protocol):
    """One device's topics (under palletizer/<cell>/) at virtual time t; {} while the device
    is not there yet (a field service before the plc welcomed it)."""

    def sample(self, t: int) -> dict[str, dict[str, Any]]: ...


class PlcHost(Protocol):
    """What hosts the PLC half: the in-process Cell, or the plc service's LinkedPlc."""

    @property
    def memory(self) -> DeviceMemory: ...
    @property
    def scans(self) -> int: ...
    @property
    def running(self) -> bool: ...


class PlcTopics:
    """plc/status, job/progress, axis/<a>/position: what the FX3U holds."""

    def __init__(self, host: PlcHost, powered: Callable[[], bool] = lambda: True) -> None:
        self.host, self.powered = host, powered

    def sample(self, t: int) -> dict[str, dict[str, Any]]:
        host = self.host
        mem = host.memory
        m, d = mem.m, mem.d
        code = int(d[_ALARM_D])
        out: dict[str, dict[str, Any]] = {
            "plc/status": {
                "virtual_time_ns": t,
                "scans": host.scans,
                "powered": self.powered(),
                "running": host.running,
                **{f: bool(m[i]) for f, i in _FLAGS.items()},
                "alarm_bits": code,
                "alarms": contract.describe_alarm(code),
            },
            "job/progress": {"virtual_time_ns": t, "boxes_placed": int(d[_BOXES_D])},
        }
        for i, a in enumerate(AXES):
            out[f"axis/{a}/position"] = {
                "virtual_time_ns": t,
                "command_pls": mem.get_s32("D", _POS_D + 2 * i),
            }
        return out


class DriveTopics:
    """drive/<a>/alarm and drive/<a>/encoder: what one MR-J4-A shows."""

    def __init__(self, axis: str, drive: Callable[[], MRJ4A | None]) -> None:
        self.axis, self.drive = axis, drive

    def sample(self, t: int) -> dict[str, dict[str, Any]]:
        drive = self.drive()
        if drive is None:
            return {}
        a = self.axis
        cmx, cdv = drive.params.gear()
        return {
            f"drive/{a}/alarm": {
                "virtual_time_ns": t,
                "state": drive.state.value,
                "alarm": alarm_text(drive.alarm),
                "warning": alarm_text(drive.warning),
                "rd": drive.rd,
                "inp": drive.inp,
            },
            f"drive/{a}/encoder": {  # from the mechanical origin, through the gear
                "virtual_time_ns": t,
                "encoder_pls": round(drive.position_enc * cdv / cmx, 1),
            },
        }


class MechanicsTopics:
    """switches, robot/joints, gripper: what the robot and its gripper do."""

    def __init__(self, mechanics: Callable[[], MechanicsStation | None]) -> None:
        self.mechanics = mechanics

    def sample(self, t: int) -> dict[str, dict[str, Any]]:
        mech = self.mechanics()
        if mech is None:
            return {}
        robot = mech.robot
        j = robot.joints()
        return {
            "switches": {
                "virtual_time_ns": t,
                **{
                    f"{a}_{name}": getattr(state, name)
                    for a, state in robot.switches().items()
                    for name in ("dog", "limit_min", "limit_max")
                },
            },
            "robot/joints": {
                "virtual_time_ns": t,
                "x_mm": round(j.x_mm, 4),
                **{
                    f"{a}_deg": round(math.degrees(v), 4)
                    for a, v in (("y", j.y_rad), ("z", j.z_rad), ("w", j.w_rad))
                },
            },
            "gripper": {
                "virtual_time_ns": t,
                "closed": robot.gripper_closed,
                "held_box": robot.held_box,
                "boxes_put_down": len(mech.placements),
            },
        }


class Clock(Protocol):
    @property
    def scans(self) -> int: ...
    @property
    def now_ns(self) -> int: ...


class DeviceTelemetry:
    """A TelemetrySource (protocols/mqtt.py) for the devices one process hosts."""

    def __init__(self, clock: Clock, parts: list[Topics]) -> None:
        self.clock, self.parts = clock, parts

    @property
    def scans(self) -> int:
        return self.clock.scans

    @property
    def virtual_time_ns(self) -> int:
        return self.clock.now_ns

    def sample(self) -> dict[str, dict[str, Any]]:
        t = self.clock.now_ns
        out: dict[str, dict[str, Any]] = {}
        for part in self.parts:
            out.update(part.sample(t))
        return out


def _absent(what: str) -> FaultError:
    return FaultError(f"{what}: not here yet (the service has not joined the plc)")


class DeviceFaults:
    """The fault table (protocols/faults.py) on the devices one process hosts. Each part is
    looked up when a fault arrives (None: not built yet); `power` and `estop` are the
    cabinet's, so only the process hosting the PLC half takes them."""

    def __init__(
        self,
        *,
        drives: dict[str, Callable[[], MRJ4A | None]],
        lines: Callable[[], LineFaults | None],
        mechanics: Callable[[], MechanicsStation | None] = lambda: None,
        estop: Callable[[bool], None] | None = None,
        power: Callable[[bool], None] | None = None,
    ) -> None:
        self.drives, self.lines, self.mechanics = drives, lines, mechanics
        self._estop, self._power = estop, power

    def _drive(self, axis: str) -> MRJ4A:
        get = self.drives.get(axis)
        if get is None:
            raise FaultError(f"drive {axis}: not hosted by this service")
        drive = get()
        if drive is None:
            raise _absent(f"drive {axis}")
        return drive

    def block_drive(self, axis: str, on: bool) -> str:
        self._drive(axis).set_blocked(on)
        return f"drive {axis} shaft {'blocked' if on else 'free'}"

    def drive_alarm(self, axis: str, code: int) -> str:
        drive = self._drive(axis)
        try:
            drive.raise_alarm(code)
        except StateError as exc:
            raise FaultError(str(exc)) from None
        return f"drive {axis} in {alarm_text(drive.alarm)}"

    def stick_switch(self, switch: str, level: bool | None) -> str:
        mech = self.mechanics()
        if mech is None:
            raise _absent("the mechanics")
        axis, name = switch.split("_", 1)
        mech.robot.stick_switch(axis, name, level)
        what = "free" if level is None else ("stuck actuated" if level else "stuck released")
        return f"switch {switch} {what}"

    def encoder_error(self, axis: str, on: bool) -> str:
        self._drive(axis).set_encoder_error(on)
        return f"encoder {axis} {'not answering (AL.20)' if on else 'answering'}"

    def power(self, on: bool) -> str:
        if self._power is None:
            raise FaultError(
                "fault/power: not in the cabinet, where every device is its own process: "
                "stop and start the services (docker compose stop/start) instead"
            )
        self._power(on)
        return f"power {'on' if on else 'off'}"

    def estop(self, pressed: bool) -> str:
        if self._estop is None:
            raise FaultError("fault/estop: the button is wired to the plc, not here")
        self._estop(pressed)
        return f"emergency stop {'pressed' if pressed else 'released'}"

    def lose_pulses(self, axis: str, pulses: int) -> str:
        lines = self.lines()
        if lines is None:
            raise _absent(f"the {axis} pulse line")
        lines.lose(axis, pulses)
        return f"{pulses} pulses to be lost on the {axis} line"
