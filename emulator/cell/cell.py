"""The virtual cell: the FX3U, its Y0-Y2 positioning, the FX2N-1PG, four MR-J4-A and the robot,
wired as the paper wires them and advanced on one integer clock.

One scan, in order (the FX3U's own cycle, then the field for one scan period):
1. input refresh: X image from the switches, the drives' outputs and the buttons;
2. the program (positioning instructions start or steer the pulse outputs);
3. END: communication service (the Modbus face's requests), output refresh;
4. the field for one scan period: Y0-Y2 and the 1PG emit pulses, the drives decode their
   PP/NP lines and follow, the robot moves, its switches change.
Everything is integer virtual time (ns); the same inputs always give the same state.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from typing import Any

from cellspec.description import CellDescription
from cellspec.loader import load_cell
from emulator.cell.config import emulator_config
from emulator.cell.faults import LineFaults
from emulator.drive.mrj4a import MRJ4A
from emulator.mechanics.robot import AXES, Robot, joint_to_enc_linear, joint_to_enc_rotary
from emulator.plc.cpu import FX3UCpu
from emulator.plc.devices import DeviceMemory
from emulator.plc.positioning.outputs import PulseOutputs
from emulator.pulse_unit.fx2n_1pg import FX2N1PG
from emulator.signals import LineSignal
from emulator.snapshots import restore_atomically

_SIGN_ON = LineSignal(0, True)
_SIGN_OFF = LineSignal(0, False)


@dataclass(frozen=True, slots=True)
class Placement:
    """Where a box was put down: the tool point and each axis's encoder, also in command
    pulses (the pulse coordinate the encoder shows)."""

    box: int
    time_ns: int
    tool_mm: tuple[float, float, float]
    encoder_enc: tuple[int, int, int, int]
    command_pls: tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class StepResult:
    """Where the clock stands after a step."""

    now_ns: int
    scans: int


def _placement_from(data: Any) -> Placement:
    """A Placement from its snapshot form [box, time_ns, tool_mm, encoder_enc, command_pls]."""
    box, time_ns, tool, enc, cmd = data
    return Placement(
        int(box),
        int(time_ns),
        (float(tool[0]), float(tool[1]), float(tool[2])),
        (int(enc[0]), int(enc[1]), int(enc[2]), int(enc[3])),
        (float(cmd[0]), float(cmd[1]), float(cmd[2]), float(cmd[3])),
    )


def default_program() -> str:
    """The shipped palletizer program (emulator/cell/programs/palletizer.il)."""
    return resources.files("emulator.cell").joinpath("programs/palletizer.il").read_text("utf-8")


class Cell:
    """The whole cell. `step(n)` runs n scans; `run_until(...)` runs until a time or condition."""

    def __init__(
        self,
        desc: CellDescription | None = None,
        *,
        program: str | None = None,
        program_file: str = "palletizer.il",
    ) -> None:
        self.desc = desc if desc is not None else load_cell()
        self.config = emu = emulator_config(self.desc)
        self.scan_period_ns = emu.plc.scan_period_ns
        self.io = emu.io
        self.now_ns = 0
        self.scans = 0
        self.estop_pressed = False
        self.powered = True
        self.pulse_outputs: PulseOutputs
        self.cpu: FX3UCpu
        self.pg = FX2N1PG()
        self.drives = {a: MRJ4A(emu.drives[a], name=a) for a in AXES}
        self.robot = Robot(self.desc.geometry, self.desc.axes, emu.switches)
        self._place_start()
        self.gripper_close_ns = emu.gripper_close_time_ms * 1_000_000
        self._grip_cmd = False
        self._grip_elapsed_ns = 0
        self._next_box = 1
        self.placements: list[Placement] = []
        self._build_plc()
        text = program if program is not None else default_program()
        self.cpu.load_program(text, file=program_file)
        self.cpu.run()
        self._bind()
        channel_axes = tuple(sorted(("x", "y", "z"), key=self.io.channel))
        self.line_faults = LineFaults(channel_axes)  # type: ignore[arg-type]

    # ---- construction ----
    def _place_start(self) -> None:
        """Put every shaft where [start] says the machine stands at power-on."""
        axes, st = self.desc.axes, self.config.start
        shafts = {
            "x": joint_to_enc_linear(st.x_mm, axes.x),
            "y": joint_to_enc_rotary(math.radians(st.y_deg), axes.y),
            "z": joint_to_enc_rotary(math.radians(st.z_deg), axes.z),
            "w": joint_to_enc_rotary(math.radians(st.w_deg), axes.w),
        }
        for a, enc in shafts.items():
            self.drives[a].place_shaft(enc)
        self.robot.set_motor_positions(shafts["x"], shafts["y"], shafts["z"], shafts["w"])

    def _build_plc(self) -> None:
        self.cpu = FX3UCpu(units={0: self.pg})
        self.pulse_outputs = PulseOutputs(self.cpu.memory)
        self.cpu.positioning = self.pulse_outputs
        self.pulse_outputs.init_defaults()

    def _bind(self) -> None:
        """Precompute index tables for the hot loop (the I/O assignment is fixed per cell)."""
        ins = self.io.inputs
        outs = self.io.outputs
        self._x = self.cpu.memory.x
        self._y = self.cpu.memory.y
        self._y_indices = tuple(
            outs[name].index
            for name in ("servo_on", "drive_reset", "x_clear", "y_clear", "z_clear", "gripper")
        )
        self._drive_list = [self.drives[a] for a in AXES]
        self._x_indices = tuple(
            ins[name].index
            for name in (
                "x_dog", "y_dog", "z_dog", "w_dog", "x_front_limit", "x_rear_limit",
                "y_plus_limit", "y_minus_limit", "z_plus_limit", "z_minus_limit",
                "x_zero", "y_zero", "z_zero", "x_inp", "y_inp", "z_inp", "w_inp",
                "x_alm", "y_alm", "z_alm", "w_alm", "servo_ready", "estop", "gripper_closed",
            )
        )  # fmt: skip
        # per pulse channel (Y000, Y001, Y002): the drive it feeds and its sign output
        by_channel = {self.io.channel(a): a for a in ("x", "y", "z")}
        self._channel_drive = [
            (self.drives[by_channel[ch]], outs[f"{by_channel[ch]}_sign"].index) for ch in range(3)
        ]
        self._last_inputs: tuple[tuple[bool, ...], ...] = ((),) * 4
        self._input_key: tuple[Any, ...] = ()  # what _last_inputs were made from

    # ---- public surface ----
    @property
    def memory(self) -> DeviceMemory:
        return self.cpu.memory

    @property
    def running(self) -> bool:
        return self.cpu.running

    @property
    def end_services(self) -> list[Callable[[], None]]:
        return self.cpu.end_services

    def step(self, scans: int = 1) -> StepResult:
        """Run `scans` whole scans. N calls of step(1) equal one call of step(N), bit for bit.
        With the power off, time passes and nothing else happens (the machine stands)."""
        if not self.powered:
            self.now_ns += scans * self.scan_period_ns
            self.scans += scans
            return StepResult(self.now_ns, self.scans)
        for _ in range(scans):
            self._scan()
        return StepResult(self.now_ns, self.scans)

    def run_until(
        self,
        *,
        time_ns: int | None = None,
        condition: Callable[[Cell], bool] | None = None,
        max_scans: int = 10_000_000,
    ) -> StepResult:
        """Run whole scans until virtual time reaches `time_ns` or `condition(cell)` holds
        (checked after each scan), at most `max_scans`; raises TimeoutError-free: returns."""
        for _ in range(max_scans):
            if time_ns is not None and self.now_ns >= time_ns:
                break
            if condition is not None and condition(self):
                break
            self.step(1)
        return StepResult(self.now_ns, self.scans)

    # ---- power, faults, snapshots ----
    def power_off(self) -> None:
        """Cut the cell's power: the PLC loses its general devices and current values (the
        latched ranges stay), the 1PG and the drives lose their state; the machine stays
        where it is, so homing is required again (docs/hardware.md#fx3u-devices;
        docs/cell.md, faults)."""
        self.cpu.power_off()
        self.pulse_outputs.power_off()
        self.pg.power_off()
        for d in self._drive_list:
            d.power_off()
        self._last_inputs = ((),) * 4
        self._input_key = ()
        self.powered = False

    def power_on(self) -> None:
        """Power back on: the PLC re-initialises its special devices and re-enters RUN."""
        self.cpu.power_on()
        self.pulse_outputs.init_defaults()
        for d in self._drive_list:
            d.power_on()
        self.powered = True

    def restore_latched(self, memory: dict[str, Any]) -> None:
        """Start from device memory saved by an earlier run (`memory.snapshot()`), as the real
        PLC starts after a power cut: the latched ranges come back (battery), everything else
        is cleared and re-initialised, the drives and the 1PG start fresh, homing is required.
        All-or-nothing: a malformed snapshot raises `StateError` and changes nothing."""
        probe = DeviceMemory(latch=self.memory.latch)
        probe.restore(memory)  # validates every table before anything is touched
        self.power_off()
        self.memory.restore(memory)
        self.memory.clear_non_latched()
        self.power_on()

    def press_estop(self, pressed: bool = True) -> None:
        """The emergency-stop button (normally closed on X014 and on every drive's EM2)."""
        self.estop_pressed = pressed

    def snapshot(self) -> dict[str, Any]:
        """The whole cell as plain data; `restore()` returns to it exactly."""
        return {
            "now_ns": self.now_ns,
            "scans": self.scans,
            "powered": self.powered,
            "estop": self.estop_pressed,
            "cpu": self.cpu.snapshot(),
            "positioning": self.pulse_outputs.snapshot(),
            "pg": self.pg.snapshot(),
            "drives": {a: d.snapshot() for a, d in self.drives.items()},
            "robot": self.robot.snapshot(),
            "gripper": [self._grip_cmd, self._grip_elapsed_ns, self._next_box],
            "placements": [
                [p.box, p.time_ns, list(p.tool_mm), list(p.encoder_enc), list(p.command_pls)]
                for p in self.placements
            ],
            "last_inputs": [list(i) for i in self._last_inputs],
        }

    def restore(self, snap: dict[str, Any]) -> None:
        """Return to a snapshot() (also one that went through JSON). A snapshot that does not
        fit raises StateError, naming the part, and leaves the cell as it was."""
        restore_atomically("cell restore", self.snapshot, self._restore, snap)

    def _restore(self, snap: dict[str, Any]) -> None:
        self.now_ns = int(snap["now_ns"])
        self.scans = int(snap["scans"])
        self.powered = bool(snap["powered"])
        self.estop_pressed = bool(snap["estop"])
        self.cpu.restore(snap["cpu"])
        self.pulse_outputs.restore(snap["positioning"])
        self.pg.restore(snap["pg"])
        for a, d in self.drives.items():
            d.restore(snap["drives"][a])
        self.robot.restore(snap["robot"])
        grip_cmd, grip_elapsed_ns, next_box = snap["gripper"]
        self._grip_cmd, self._grip_elapsed_ns = bool(grip_cmd), int(grip_elapsed_ns)
        self._next_box = int(next_box)
        self.placements = [_placement_from(p) for p in snap["placements"]]
        self._last_inputs = tuple(tuple(i) for i in snap["last_inputs"])
        self._input_key = ()  # recompute the drives' inputs at the next scan

    # ---- the scan ----
    def _scan(self) -> None:
        # (spelled out, with the index tables of _bind unpacked: this runs 1000 times per
        # simulated second, and every Python-level operation here costs ~10 ns)
        x = self._x
        y = self._y
        robot = self.robot
        dx, dy, dz, dw = self._drive_list
        sx, sy, sz, sww = robot.switch_states
        # 1. input refresh (indices unpacked from the I/O assignment, see _bind)
        (
            i_xdog, i_ydog, i_zdog, i_wdog, i_xfl, i_xrl, i_ypl, i_yml, i_zpl, i_zml,
            i_xz, i_yz, i_zz, i_xinp, i_yinp, i_zinp, i_winp, i_xalm, i_yalm, i_zalm, i_walm,
            i_rd, i_estop, i_grip,
        ) = self._x_indices  # fmt: skip
        x[i_xdog] = sx.dog
        x[i_ydog] = sy.dog
        x[i_zdog] = sz.dog
        x[i_wdog] = sww.dog
        x[i_xfl] = sx.limit_min
        x[i_xrl] = sx.limit_max
        x[i_ypl] = sy.limit_max
        x[i_yml] = sy.limit_min
        x[i_zpl] = sz.limit_max
        x[i_zml] = sz.limit_min
        x[i_xz], x[i_xinp], x[i_xalm], x_rd = dx.outputs()  # (OP, INP, ALM, RD)
        x[i_yz], x[i_yinp], x[i_yalm], y_rd = dy.outputs()
        x[i_zz], x[i_zinp], x[i_zalm], z_rd = dz.outputs()
        _, x[i_winp], x[i_walm], w_rd = dw.outputs()  # (the wrist's Z goes to the 1PG)
        x[i_rd] = x_rd and y_rd and z_rd and w_rd
        estop = self.estop_pressed
        x[i_estop] = not estop
        x[i_grip] = robot.gripper_closed
        # 2.-3. program, END (communication service), output refresh
        dt = self.scan_period_ns
        self.cpu.scan(self.now_ns, dt)
        # 4. the field for one scan period: the drives' inputs first (set_inputs only on a
        # change: it is edge-aware), then the pulse lines over the period
        o_son, o_res, o_xc, o_yc, o_zc, o_grip = self._y_indices
        pg = self.pg
        key = (y[o_son], y[o_res], y[o_xc], y[o_yc], y[o_zc], pg.clr, estop, sx, sy, sz, sww)
        if key != self._input_key:
            self._input_key = key
            self._drive_inputs(key)
        (d0, s0), (d1, s1), (d2, s2) = self._channel_drive
        l0, l1, l2 = self.pulse_outputs.advance(dt)
        fp, rp = pg.advance(dt, dog=sww.dog, pg0=dw.op)
        if self.line_faults.pending_pls:  # injected: pulses lost on a line (faults.py)
            l0, l1, l2, fp, rp = self.line_faults.apply(l0, l1, l2, fp, rp)
        d0.advance(dt, l0, _SIGN_ON if y[s0] else _SIGN_OFF)
        d1.advance(dt, l1, _SIGN_ON if y[s1] else _SIGN_OFF)
        d2.advance(dt, l2, _SIGN_ON if y[s2] else _SIGN_OFF)
        dw.advance(dt, fp, rp)
        robot.set_motor_positions(
            dx.position_enc, dy.position_enc, dz.position_enc, dw.position_enc
        )
        grip = y[o_grip]
        if grip != self._grip_cmd or grip != robot.gripper_closed:
            self._gripper(bool(grip), dt)
        self.now_ns += dt
        self.scans += 1

    def _drive_inputs(self, key: tuple[Any, ...]) -> None:
        """Set the drives' input terminals from the Y image, the switches and the E-stop:
        SON, LSP/LSN (the limit switches, normally closed), EM2, RES, CR (the clear signal)."""
        son, res, xc, yc, zc, pg_clr, estop, sx, sy, sz, sww = key
        em2 = not estop
        inputs = (
            (bool(son), not sx.limit_max, not sx.limit_min, em2, bool(res), bool(xc)),
            (bool(son), not sy.limit_max, not sy.limit_min, em2, bool(res), bool(yc)),
            (bool(son), not sz.limit_max, not sz.limit_min, em2, bool(res), bool(zc)),
            (bool(son), not sww.limit_max, not sww.limit_min, em2, bool(res), pg_clr),
        )
        for d, new, old in zip(self._drive_list, inputs, self._last_inputs, strict=True):
            if new != old:
                son_, lsp, lsn, em2_, res_, cr = new
                d.set_inputs(son=son_, lsp=lsp, lsn=lsn, em2=em2_, res=res_, cr=cr)
        self._last_inputs = inputs

    def _gripper(self, command: bool, dt_ns: int) -> None:  # only called while changing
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
            self.placements.append(self._placement(box))

    def _placement(self, box: int) -> Placement:
        d = self.drives
        return Placement(
            box=box,
            time_ns=self.now_ns,
            tool_mm=self.robot.tool_point_mm(),
            encoder_enc=tuple(d[a].position_enc for a in AXES),  # type: ignore[arg-type]
            command_pls=tuple(self.encoder_in_command_pulses(a) for a in AXES),  # type: ignore[arg-type]
        )

    def encoder_in_command_pulses(self, axis: str) -> float:
        """An axis's encoder feedback in command pulses (through its electronic gear), from the
        mechanical origin (joint 0, a Z phase), so it reads as the pulse coordinate the axis
        actually stands at."""
        drive = self.drives[axis]
        cmx, cdv = drive.params.gear()
        return drive.position_enc * cdv / cmx
