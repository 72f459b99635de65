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

from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from typing import Any

from cellspec.description import CellDescription
from cellspec.loader import load_cell
from emulator.cell.config import emulator_config
from emulator.cell.faults import LineFaults
from emulator.cell.field import DriveStation, MechanicsStation, Placement, start_shafts
from emulator.cell.plc_side import PlcSide
from emulator.drive.mrj4a import MRJ4A
from emulator.mechanics.robot import AXES, Robot
from emulator.plc.cpu import FX3UCpu
from emulator.plc.devices import DeviceMemory
from emulator.plc.positioning.outputs import PulseOutputs
from emulator.pulse_unit.fx2n_1pg import FX2N1PG
from emulator.snapshots import restore_atomically

__all__ = ["AXES", "Cell", "Placement", "StepResult", "cell_snapshot", "default_program"]


@dataclass(frozen=True, slots=True)
class StepResult:
    """Where the clock stands after a step."""

    now_ns: int
    scans: int


def default_program() -> str:
    """The shipped palletizer program (emulator/cell/programs/palletizer.il)."""
    return resources.files("emulator.cell").joinpath("programs/palletizer.il").read_text("utf-8")


def cell_snapshot(
    *,
    now_ns: int,
    scans: int,
    powered: bool,
    plc: dict[str, Any],
    drives: dict[str, dict[str, Any]],
    mechanics: dict[str, Any],
    last_inputs: list[list[bool]],
) -> dict[str, Any]:
    """The whole cell's snapshot form from its parts: the in-process Cell and the field link's
    master (which gathers the parts from the services) both build it here."""
    return {
        "now_ns": now_ns,
        "scans": scans,
        "powered": powered,
        "estop": plc["estop"],
        "cpu": plc["cpu"],
        "positioning": plc["positioning"],
        "pg": plc["pg"],
        "drives": drives,
        "robot": mechanics["robot"],
        "gripper": mechanics["gripper"],
        "placements": mechanics["placements"],
        "last_inputs": last_inputs,
    }


class Cell:
    """The whole cell. `step(n)` runs n scans; `run_until(...)` runs until a time or condition.

    The scan is the PLC half's (`PlcSide.scan`), then the field's for one scan period: each
    drive station, then the mechanics. The field link's services run the same three parts in
    separate processes."""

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
        self.powered = True
        self.drives = {a: MRJ4A(emu.drives[a], name=a) for a in AXES}
        self.robot = Robot(self.desc.geometry, self.desc.axes, emu.switches)
        self.mechanics = MechanicsStation(
            self.robot,
            gripper_close_ns=emu.gripper_close_time_ms * 1_000_000,
            gear=lambda a: self.drives[a].params.gear(),
        )
        self._place_start()
        text = program if program is not None else default_program()
        self.plc = PlcSide(emu, text, program_file=program_file)
        self.line_faults = LineFaults()
        self._drive_list = [self.drives[a] for a in AXES]
        self._stations = [DriveStation(d) for d in self._drive_list]

    def _place_start(self) -> None:
        """Put every shaft where [start] says the machine stands at power-on."""
        shafts = start_shafts(self.desc)
        for a, enc in shafts.items():
            self.drives[a].place_shaft(enc)
        self.robot.set_motor_positions(shafts["x"], shafts["y"], shafts["z"], shafts["w"])

    # ---- public surface ----
    @property
    def cpu(self) -> FX3UCpu:
        return self.plc.cpu

    @property
    def pulse_outputs(self) -> PulseOutputs:
        return self.plc.pulse_outputs

    @property
    def pg(self) -> FX2N1PG:
        return self.plc.pg

    @property
    def estop_pressed(self) -> bool:
        return self.plc.estop_pressed

    @property
    def placements(self) -> list[Placement]:
        return self.mechanics.placements

    @property
    def gripper_close_ns(self) -> int:
        return self.mechanics.gripper_close_ns

    @property
    def memory(self) -> DeviceMemory:
        return self.plc.cpu.memory

    @property
    def running(self) -> bool:
        return self.plc.cpu.running

    @property
    def end_services(self) -> list[Callable[[], None]]:
        return self.plc.cpu.end_services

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
        self.plc.power_off()
        for st in self._stations:
            st.drive.power_off()
            st.last_inputs = ()
        self.powered = False

    def power_on(self) -> None:
        """Power back on: the PLC re-initialises its special devices and re-enters RUN."""
        self.plc.power_on()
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
        self.plc.estop_pressed = pressed

    def snapshot(self) -> dict[str, Any]:
        """The whole cell as plain data; `restore()` returns to it exactly."""
        return cell_snapshot(
            now_ns=self.now_ns,
            scans=self.scans,
            powered=self.powered,
            plc=self.plc.snapshot(),
            drives={a: d.snapshot() for a, d in self.drives.items()},
            mechanics=self.mechanics.snapshot(),
            last_inputs=[list(st.last_inputs) for st in self._stations],
        )

    def restore(self, snap: dict[str, Any]) -> None:
        """Return to a snapshot() (also one that went through JSON). A snapshot that does not
        fit raises StateError, naming the part, and leaves the cell as it was."""
        restore_atomically("cell restore", self.snapshot, self._restore, snap)

    def _restore(self, snap: dict[str, Any]) -> None:
        self.now_ns = int(snap["now_ns"])
        self.scans = int(snap["scans"])
        self.powered = bool(snap["powered"])
        self.plc.restore(snap)
        for a, d in self.drives.items():
            d.restore(snap["drives"][a])
        self.mechanics.restore(snap)
        for st, last in zip(self._stations, snap["last_inputs"], strict=True):
            st.last_inputs = tuple(last)

    # ---- the scan ----
    def _scan(self) -> None:
        robot = self.robot
        dx, dy, dz, dw = self._drive_list
        now = self.now_ns
        dt = self.scan_period_ns
        terminals, lines, grip = self.plc.scan(
            now,
            (dx.outputs(), dy.outputs(), dz.outputs(), dw.outputs()),
            robot.switch_states,
            robot.gripper_closed,
        )
        tx, ty, tz, tw = terminals
        if self.line_faults.pending_pls:  # injected: pulses lost on a line (faults.py)
            lines = self.line_faults.apply(lines)
        (ppx, npx), (ppy, npy), (ppz, npz), (ppw, npw) = lines
        stx, sty, stz, stw = self._stations
        stx.interval(dt, tx, ppx, npx)
        sty.interval(dt, ty, ppy, npy)
        stz.interval(dt, tz, ppz, npz)
        stw.interval(dt, tw, ppw, npw)
        self.mechanics.interval(
            now, dt, (dx.position_enc, dy.position_enc, dz.position_enc, dw.position_enc), grip
        )
        self.now_ns = now + dt
        self.scans += 1

    def encoder_in_command_pulses(self, axis: str) -> float:
        """An axis's encoder feedback in command pulses (through its electronic gear), from the
        mechanical origin (joint 0, a Z phase), so it reads as the pulse coordinate the axis
        actually stands at."""
        drive = self.drives[axis]
        cmx, cdv = drive.params.gear()
        return drive.position_enc * cdv / cmx
