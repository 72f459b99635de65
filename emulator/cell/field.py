"""The cabinet's field half: a drive on its terminal strip, and the robot with its gripper.

Each station takes what its wires carried over one interval and advances its device; the
in-process Cell calls them directly, the `palletizer drive` and `palletizer mechanics`
services call the very same methods with what the field link delivered.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from cellspec.description import CellDescription
from emulator.cell.config import emulator_config
from emulator.cell.plc_side import Terminals
from emulator.drive.mrj4a import MRJ4A
from emulator.mechanics.robot import AXES, Robot, joint_to_enc_linear, joint_to_enc_rotary
from emulator.signals import LineSignal


@dataclass(frozen=True, slots=True)
class Placement:
    """Where a box was put down: the tool point and each axis's encoder, also in command
    pulses (the pulse coordinate the encoder shows)."""

    box: int
    time_ns: int
    tool_mm: tuple[float, float, float]
    encoder_enc: tuple[int, int, int, int]
    command_pls: tuple[float, float, float, float]


def start_shafts(desc: CellDescription) -> dict[str, int]:
    """Every shaft where [start] says the machine stands at power-on, encoder pulses."""
    axes, st = desc.axes, emulator_config(desc).start
    return {
        "x": joint_to_enc_linear(st.x_mm, axes.x),
        "y": joint_to_enc_rotary(math.radians(st.y_deg), axes.y),
        "z": joint_to_enc_rotary(math.radians(st.z_deg), axes.z),
        "w": joint_to_enc_rotary(math.radians(st.w_deg), axes.w),
    }


class DriveStation:
    """One MR-J4-A and the terminals it was last given (set_inputs is edge-aware, so it is
    called only when a terminal changed)."""

    __slots__ = ("drive", "last_inputs")

    def __init__(self, drive: MRJ4A) -> None:
        self.drive = drive
        self.last_inputs: Terminals | tuple[()] = ()

    def interval(self, dt_ns: int, terminals: Terminals, pp: LineSignal, np: LineSignal) -> None:
        """The terminals for the coming interval, then dt_ns with what PP and NP carried."""
        if terminals is not self.last_inputs and terminals != self.last_inputs:
            son, lsp, lsn, em2, res, cr = terminals
            self.drive.set_inputs(son=son, lsp=lsp, lsn=lsn, em2=em2, res=res, cr=cr)
            self.last_inputs = terminals
        if pp.zero_stop or np.zero_stop:  # the PLC stops these pulses at the Z phase
            self.drive.advance_to_zero_stop(dt_ns, pp, np)
        else:
            self.drive.advance(dt_ns, pp, np)


class MechanicsStation:
    """The robot driven by the four shafts, and the solenoid gripper with its box count and
    the record of where each box was put down."""

    def __init__(
        self,
        robot: Robot,
        *,
        gripper_close_ns: int,
        gear: Callable[[str], tuple[int, int]],
    ) -> None:
        self.robot = robot
        self.gripper_close_ns = gripper_close_ns
        self._gear = gear  # axis -> (CMX, CDV), for a placement's command pulses
        self._grip_cmd = False
        self._grip_elapsed_ns = 0
        self._last_dt_ns = 0
        self._next_box = 1
        self.placements: list[Placement] = []

    def interval(
        self, now_ns: int, dt_ns: int, shafts_enc: tuple[int, int, int, int], grip: bool
    ) -> None:
        """The shafts where the interval starting at now_ns left them; the solenoid's command."""
        robot = self.robot
        robot.set_motor_positions(*shafts_enc)
        self._last_dt_ns = dt_ns
        if grip != self._grip_cmd or grip != robot.gripper_closed:
            self._gripper(grip, now_ns, dt_ns)

    def gripper_quiet(self) -> int:
        """While the gripper times a command: how many more intervals like the last (its
        length, the same command) leave the sensor as it is (the close time not yet reached:
        `_gripper`); 0 otherwise. For the field link (docs/services.md)."""
        dt = self._last_dt_ns
        if self._grip_cmd == self.robot.gripper_closed or dt <= 0:
            return 0
        left = self.gripper_close_ns - self._grip_elapsed_ns
        return max(0, min(0xFFFF, -(-left // dt) - 1))

    def _gripper(self, command: bool, now_ns: int, dt_ns: int) -> None:  # only while changing
        """The solenoid gripper: the sensor follows the command after the close time (R).
        Closing takes the next box; opening records where that box was put down."""
        robot = self.robot
        if command != self._grip_cmd:
            self._grip_cmd = command
            self._grip_elapsed_ns = 0
        if command == robot.gripper_closed:
            return
        self._grip_elapsed_ns += dt_ns
        if self._grip_elapsed_ns < self.gripper_close_ns:
            return
        if command:
            robot.close_gripper(self._next_box)
            self._next_box += 1
            return
        box = robot.open_gripper()
        if box is not None:
            self.placements.append(self._placement(box, now_ns))

    def _placement(self, box: int, now_ns: int) -> Placement:
        enc = tuple(self.robot.snapshot()["motor_enc"])
        cmd = []
        for a, e in zip(AXES, enc, strict=True):
            cmx, cdv = self._gear(a)
            cmd.append(e * cdv / cmx)
        return Placement(
            box=box,
            time_ns=now_ns,
            tool_mm=self.robot.tool_point_mm(),
            encoder_enc=enc,
            command_pls=tuple(cmd),
        )

    def snapshot(self) -> dict[str, Any]:
        """The parts of the Cell snapshot the mechanics own."""
        return {
            "robot": self.robot.snapshot(),
            "gripper": [self._grip_cmd, self._grip_elapsed_ns, self._next_box],
            "placements": [
                [p.box, p.time_ns, list(p.tool_mm), list(p.encoder_enc), list(p.command_pls)]
                for p in self.placements
            ],
        }

    def restore(self, snap: dict[str, Any]) -> None:
        """Back to a snapshot() (the Cell restores atomically around it)."""
        self.robot.restore(snap["robot"])
        grip_cmd, grip_elapsed_ns, next_box = snap["gripper"]
        self._grip_cmd, self._grip_elapsed_ns = bool(grip_cmd), int(grip_elapsed_ns)
        self._next_box = int(next_box)
        self.placements = [placement_from(p) for p in snap["placements"]]


def placement_from(data: Any) -> Placement:
    """A Placement from its snapshot form [box, time_ns, tool_mm, encoder_enc, command_pls]."""
    box, time_ns, tool, enc, cmd = data
    return Placement(
        int(box),
        int(time_ns),
        (float(tool[0]), float(tool[1]), float(tool[2])),
        (int(enc[0]), int(enc[1]), int(enc[2]), int(enc[3])),
        (float(cmd[0]), float(cmd[1]), float(cmd[2]), float(cmd[3])),
    )
