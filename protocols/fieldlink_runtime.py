"""The PLC service's clock: the PLC half scanning, the field link exchanging every interval.

`LinkedPlc` is the clock master: each scan runs `PlcSide.scan` (the same code the in-process
Cell runs) on what the field last reported, then one `FieldMaster.interval` exchange.
Lockstep (`run(None)`, or `step()`): the next scan waits for every answer, so the result is
bit-identical to the in-process Cell. Paced (`run(speed)`): scans are due at speed × wall time
as in protocols/pacing.py; a station that misses the reply deadline is a dead device.
`LinkedCell` wraps it in a private event loop with the Cell's synchronous surface (step,
memory, now_ns, snapshot) for tests and benchmarks.
"""

from __future__ import annotations

import asyncio
import time
from array import array
from collections.abc import Callable
from typing import Any

from cellspec.description import CellDescription
from emulator.cell.cell import StepResult, cell_snapshot, default_program
from emulator.cell.config import emulator_config
from emulator.cell.field import start_shafts
from emulator.cell.plc_side import PlcSide
from emulator.mechanics.robot import Robot
from emulator.plc.devices import DeviceMemory
from protocols.fieldlink import AXES, FieldLinkError
from protocols.fieldlink_master import FieldMaster
from protocols.pacing import precise_event_loop, run_paced_scans

LOCKSTEP_YIELD_SCANS = 64  # lockstep: the loop gets a turn at least every this many scans


class LinkedPlc:
    """The PLC half plus the field link's master (see the module doc)."""

    def __init__(
        self,
        desc: CellDescription,
        *,
        program: str | None = None,
        program_file: str = "palletizer.il",
        host: str = "127.0.0.1",
        port: int = 0,
        path: str | None = None,
        reply_timeout_s: float = 10.0,
    ) -> None:
        self.desc = desc
        text = program if program is not None else default_program()
        emu = emulator_config(desc)
        self.plc = PlcSide(emu, text, program_file=program_file)
        shafts = start_shafts(desc)
        # the switches at the start position, until the mechanics report theirs (joining)
        robot = Robot(desc.geometry, desc.axes, emu.switches)
        robot.set_motor_positions(*(shafts[a] for a in AXES))
        self.master = FieldMaster(
            shafts_enc=shafts,
            switches=robot.switch_states,
            host=host,
            port=port,
            path=path,
            reply_timeout_s=reply_timeout_s,
        )
        self.scan_period_ns = self.plc.scan_period_ns
        self.now_ns = 0
        self.scans = 0
        self.lateness_ns = array("q")  # paced: per scan, how late it started (wall ns)

    # ---- what the Modbus face needs (protocols.pacing.Scannable) ----
    @property
    def memory(self) -> DeviceMemory:
        return self.plc.cpu.memory

    @property
    def running(self) -> bool:
        return self.plc.cpu.running

    @property
    def end_services(self) -> list[Callable[[], None]]:
        return self.plc.cpu.end_services

    # ---- the clock ----
    async def step(self, scans: int = 1) -> StepResult:
        """Run `scans` scans, each waiting for the field's answers (lockstep)."""
        plc, master, image, dt = self.plc, self.master, self.master.image, self.scan_period_ns
        outputs = image.outputs
        for _ in range(scans):
            command = plc.scan(
                self.now_ns,
                (outputs["x"], outputs["y"], outputs["z"], outputs["w"]),
                image.switches,
                image.gripper_closed,
            )
            await master.interval(self.now_ns, dt, command)
            self.now_ns += dt
            self.scans += 1
        return StepResult(self.now_ns, self.scans)

    async def run(
        self, speed: float | None, *, clock_ns: Callable[[], int] = time.monotonic_ns
    ) -> None:
        """Scan until cancelled: lockstep as fast as the field answers (speed None), or paced
        at speed × wall time (lateness of every scan kept in `lateness_ns`)."""
        if speed is None:
            while True:
                for _ in range(LOCKSTEP_YIELD_SCANS):
                    await self.step(1)
                # a step awaits only the live stations' answers: with none left it never gives
                # the loop a turn, and Modbus, the health probe and SIGTERM would wait for ever
                await asyncio.sleep(0)
        await run_paced_scans(
            lambda: self.step(1), speed, self.scan_period_ns, self.lateness_ns, clock_ns=clock_ns
        )

    async def snapshot(self) -> dict[str, Any]:
        """The multi-process cell's snapshot, in the in-process Cell's form (cell_snapshot):
        the PLC half here, the drives and the mechanics gathered from their services."""
        parts = await self.master.snapshots()
        missing = [a for a in AXES if a not in parts["drives"]] + (
            [] if "robot" in parts else ["mechanics"]
        )
        if missing:
            raise FieldLinkError(f"snapshot: not connected: {', '.join(missing)}")
        return cell_snapshot(
            now_ns=self.now_ns,
            scans=self.scans,
            powered=True,
            plc=self.plc.snapshot(),
            drives={a: parts["drives"][a] for a in AXES},
            mechanics=parts,
            last_inputs=[parts["last_inputs"][a] for a in AXES],
        )


class LinkedCell:
    """A LinkedPlc on a private event loop, with the Cell's synchronous surface: the field
    services (other processes) connect to `address`; `start()` waits for all of them."""

    def __init__(self, desc: CellDescription, **kwargs: Any) -> None:
        self.desc = desc
        self.loop = precise_event_loop()
        self.linked = LinkedPlc(desc, **kwargs)
        self.loop.run_until_complete(self.linked.master.__aenter__())

    @property
    def address(self) -> str:
        return self.linked.master.address

    def start(self, devices: set[str], timeout_s: float = 60.0) -> None:
        """Wait until every device in `devices` has joined."""
        self.loop.run_until_complete(self.linked.master.wait_for(devices, timeout_s))

    @property
    def memory(self) -> DeviceMemory:
        return self.linked.memory

    @property
    def now_ns(self) -> int:
        return self.linked.now_ns

    @property
    def scans(self) -> int:
        return self.linked.scans

    @property
    def scan_period_ns(self) -> int:
        return self.linked.scan_period_ns

    def step(self, scans: int = 1) -> StepResult:
        return self.loop.run_until_complete(self.linked.step(scans))

    def snapshot(self) -> dict[str, Any]:
        return self.loop.run_until_complete(self.linked.snapshot())

    def encoder_in_command_pulses(self, axis: str) -> float:
        """As Cell's, from the shaft the drive last reported and its gear in the cell file."""
        cmx, cdv = emulator_config(self.desc).drives[axis].gear()
        master = self.linked.master
        self.loop.run_until_complete(master.drain())  # (answers to promised intervals owed)
        return master.image.shafts_enc[axis] * cdv / cmx

    def close(self) -> None:
        self.loop.run_until_complete(self.linked.master.__aexit__(None, None, None))
        self.loop.close()
