"""The single-process cell's face on MQTT: what it publishes (`CellTelemetry`) and how it takes
injected faults (`CellFaults`). A per-device service writes its own pair for the devices it
hosts; protocols/mqtt.py only needs a `TelemetrySource` and a `FaultTarget`.

Every payload carries the virtual time (`virtual_time_ns`) and names its units in its keys.
Reading is between scans (the runtime steps whole scans between event-loop turns), so one
sample always shows one scan.
"""

from __future__ import annotations

import math
from typing import Any

from cellspec.errors import StateError
from emulator.cell import AXES, Cell
from protocols import contract
from protocols.faults import FaultError

_STATUS_FLAGS = ("homed", "homing", "moving", "move_done", "in_position", "gripped", "alarm",
                 "estop", "servo_ready")  # fmt: skip
_JOINT_KEYS = {"x": "joint_mm", "y": "joint_deg", "z": "joint_deg", "w": "joint_deg"}


def alarm_text(code: int | None) -> str | None:
    """An MR-J4 alarm or warning as the display shows it ("AL.52"), None for none."""
    return None if code is None else f"AL.{code:02X}"


class CellTelemetry:
    """Topic (under palletizer/<cell>/) → payload for the whole cell, sampled on demand."""

    def __init__(self, cell: Cell) -> None:
        self.cell = cell
        self._flags = {f: contract.INDEX[f"st_{f}"] for f in _STATUS_FLAGS}
        self._alarm_d = contract.INDEX["alarm_code"]
        self._boxes_d = contract.INDEX["boxes_placed"]
        self._pos_d = contract.INDEX["position_x"]

    @property
    def scans(self) -> int:
        return self.cell.scans

    @property
    def virtual_time_ns(self) -> int:
        return self.cell.now_ns

    def sample(self) -> dict[str, dict[str, Any]]:
        cell = self.cell
        mem = cell.memory
        t = cell.now_ns
        m, d = mem.m, mem.d
        code = int(d[self._alarm_d])
        out: dict[str, dict[str, Any]] = {
            "plc/status": {
                "virtual_time_ns": t,
                "scans": cell.scans,
                "powered": cell.powered,
                "running": cell.running,
                **{f: bool(m[i]) for f, i in self._flags.items()},
                "alarm_bits": code,
                "alarms": contract.describe_alarm(code),
            },
            "job/progress": {
                "virtual_time_ns": t,
                "boxes_placed": int(d[self._boxes_d]),
                "boxes_put_down": len(cell.placements),
                "gripper_closed": cell.robot.gripper_closed,
                "held_box": cell.robot.held_box,
            },
            "switches": {
                "virtual_time_ns": t,
                **{
                    f"{a}_{name}": getattr(state, name)
                    for a, state in cell.robot.switches().items()
                    for name in ("dog", "limit_min", "limit_max")
                },
            },
        }
        joints = cell.robot.joints()
        joint_values = (joints.x_mm, *map(math.degrees, (joints.y_rad, joints.z_rad, joints.w_rad)))
        for i, a in enumerate(AXES):
            drive = cell.drives[a]
            out[f"axis/{a}/position"] = {
                "virtual_time_ns": t,
                "command_pls": mem.get_s32("D", self._pos_d + 2 * i),
                "encoder_pls": round(cell.encoder_in_command_pulses(a), 1),
                _JOINT_KEYS[a]: round(joint_values[i], 4),
            }
            out[f"drive/{a}/alarm"] = {
                "virtual_time_ns": t,
                "state": drive.state.value,
                "alarm": alarm_text(drive.alarm),
                "warning": alarm_text(drive.warning),
                "rd": drive.rd,
                "inp": drive.inp,
            }
        return out


class CellFaults:
    """The fault table (protocols/faults.py) applied to the in-process cell."""

    def __init__(self, cell: Cell) -> None:
        self.cell = cell

    def block_drive(self, axis: str, on: bool) -> str:
        self.cell.drives[axis].set_blocked(on)
        return f"drive {axis} shaft {'blocked' if on else 'free'}"

    def drive_alarm(self, axis: str, code: int) -> str:
        try:
            self.cell.drives[axis].raise_alarm(code)
        except StateError as exc:
            raise FaultError(str(exc)) from None
        return f"drive {axis} in {alarm_text(self.cell.drives[axis].alarm)}"

    def stick_switch(self, switch: str, level: bool | None) -> str:
        axis, name = switch.split("_", 1)
        self.cell.robot.stick_switch(axis, name, level)
        what = "free" if level is None else ("stuck actuated" if level else "stuck released")
        return f"switch {switch} {what}"

    def encoder_error(self, axis: str, on: bool) -> str:
        self.cell.drives[axis].set_encoder_error(on)
        return f"encoder {axis} {'not answering (AL.20)' if on else 'answering'}"

    def power(self, on: bool) -> str:
        cell = self.cell
        if on and not cell.powered:
            cell.power_on()
        elif not on and cell.powered:
            cell.power_off()
        return f"power {'on' if on else 'off'}"

    def estop(self, pressed: bool) -> str:
        self.cell.press_estop(pressed)
        return f"emergency stop {'pressed' if pressed else 'released'}"

    def lose_pulses(self, axis: str, pulses: int) -> str:
        self.cell.line_faults.lose(axis, pulses)
        return f"{pulses} pulses to be lost on the {axis} line"
