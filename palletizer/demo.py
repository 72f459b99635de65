"""`palletizer demo`: the cell and the HMI in one process, over a real loopback Modbus TCP socket.

The cell serves Modbus on 127.0.0.1 (a free port); the HMI connects to it like any client,
homes the robot and palletizes the job; the summary then puts what the HMI saw next to what
the cell measured (encoders, arrival times), which only a demo that owns both can do.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import sys
import time
from dataclasses import asdict, dataclass, field
from importlib import resources
from typing import Any

from cellspec.loader import load_cell
from emulator.cell import AXES, Cell
from emulator.plc.positioning.devices import M_BUSY, m_block
from hmi.client import HOME_TIMEOUT_S, PlcClient
from hmi.job import JobResult, ProgressBar, run_job
from hmi.links import ModbusLink
from hmi.plan import plan_job
from hmi.plc_kinematics_job import PlcKinematicsResult, run_plc_kinematics_job
from protocols import contract
from protocols.modbus_server import ModbusServer
from protocols.pacing import CellRuntime, precise_event_loop

DEMO_FREE_POLL_S = 0.001  # wall seconds between HMI polls at --speed max (ours)

# Busy flags of the pulse outputs, per axis: M8340 (Y000), M8350 (Y001), M8360 (Y002);
# x → Y000, z → Y001, y → Y002 as emulator/cell/wiring.py wires them.
_BUSY_M = {a: m_block(channel) + M_BUSY for a, channel in (("x", 0), ("z", 1), ("y", 2))}


@dataclass(slots=True)
class MoveRecord:
    start_ns: int
    seen_busy: set[str] = field(default_factory=set)
    end_ns: dict[str, int] = field(default_factory=dict)


class ArrivalObserver:
    """END service: per linked move, when each moving axis's pulse output finished (to the
    scan), and at each move's end (all outputs done, all drives INP) how far each encoder
    stands from its target, in command pulses: at most PA10 by the program's own rule."""

    def __init__(self, cell: Cell) -> None:
        self.cell = cell
        self.moving_m = contract.INDEX["st_moving"]
        self.done_m = contract.INDEX["st_move_done"]
        self.target_d = contract.INDEX["target_x"]
        self.freq_d = contract.INDEX["freq_x"]
        self._was_moving = False
        self._was_done = False
        self._current: MoveRecord | None = None
        self._moving_axes: tuple[str, ...] = ()
        self.largest_spread_ns = 0
        self.largest_error_pls = dict.fromkeys(AXES, 0.0)
        self.moves = 0

    def __call__(self) -> None:
        mem = self.cell.memory
        m = mem.m
        moving = bool(m[self.moving_m])
        if moving and not self._was_moving:
            self._current = MoveRecord(self.cell.now_ns)
            self._moving_axes = tuple(
                a for i, a in enumerate(AXES) if mem.get_s32("D", self.freq_d + 2 * i) != 0
            )
        if moving and self._current is not None:
            rec = self._current
            for a in self._moving_axes:
                if a in rec.end_ns:
                    continue
                if self._busy(a):
                    rec.seen_busy.add(a)
                elif a in rec.seen_busy:
                    rec.end_ns[a] = self.cell.now_ns
        done = bool(m[self.done_m])
        if done and not self._was_done and self._current is not None:
            self._finish(self._current)
            self._current = None
        self._was_moving, self._was_done = moving, done

    def _busy(self, axis: str) -> bool:
        if axis == "w":  # the unit's own status (BFM#28 b0 READY), as the 1PG has it now
            return not self.cell.pg.read_bfm(28) & 1
        return bool(self.cell.memory.m[_BUSY_M[axis]])

    def _finish(self, rec: MoveRecord) -> None:
        self.moves += 1
        if len(rec.end_ns) >= 2:
            spread = max(rec.end_ns.values()) - min(rec.end_ns.values())
            self.largest_spread_ns = max(self.largest_spread_ns, spread)
        mem = self.cell.memory
        for i, a in enumerate(AXES):
            target = mem.get_s32("D", self.target_d + 2 * i)
            err = abs(self.cell.encoder_in_command_pulses(a) - target)
            self.largest_error_pls[a] = max(self.largest_error_pls[a], err)


@dataclass(frozen=True, slots=True)
class DemoSummary:
    boxes_planned: int
    boxes_placed: int  # the PLC's counter (D500), read over Modbus
    boxes_put_down: int  # what the cell saw released while held
    homing_s: float  # simulated
    job_s: float  # simulated, from the first move after homing to the last release
    cycle_s_per_box: float
    wall_s: float
    sim_per_wall: float
    largest_error_pls: dict[str, float]  # at move done (INP), every move
    largest_place_error_pls: dict[str, float]  # at each box's release
    largest_arrival_spread_ms: float
    scan_period_ms: float
    inp_window_pls: int  # the drives' PA10 (largest over the four)
    speed: str
    modbus_requests: int

    def to_text(self) -> str:
        """The summary for a reader who has not seen the source: each figure says what it
        measures, in what unit, and what bounds it."""
        err = ", ".join(f"{a} {v:.1f}" for a, v in self.largest_error_pls.items())
        place = ", ".join(f"{a} {v:.2f}" for a, v in self.largest_place_error_pls.items())
        scan = f"{self.scan_period_ms:g} ms"
        return "\n".join(
            [
                f"boxes placed: {self.boxes_placed} of {self.boxes_planned} by the PLC's counter "
                f"(D500, read over Modbus); the cell saw {self.boxes_put_down} put down",
                f"homing: {self.homing_s:.3f} s of simulated time",
                f"job: {self.job_s:.3f} s of simulated time from homed to the last move, "
                f"{self.cycle_s_per_box:.3f} s per box",
                f"wall time: {self.wall_s:.3f} s, {self.sim_per_wall:.1f} simulated s per wall s "
                f"(speed {self.speed}{': as fast as this machine runs' * (self.speed == 'max')})",
                f"largest error when a move was reported done (encoder vs target, command "
                f"pulses): {err}; inside the drive's in-position window PA10 = "
                f"{self.inp_window_pls} pulses (INP), plus what the motor moves between the "
                f"PLC reading INP at the start of a scan and reporting done at its end "
                f"(one scan, {scan})",
                f"largest error at each box's release (encoder vs the box's place, command "
                f"pulses): {place}; the motor settles on after INP",
                f"largest spread of the axes' arrival times within one linked move: "
                f"{self.largest_arrival_spread_ms:.3f} ms (measured to the scan, {scan}; "
                "eqs. 17-18 make the axes arrive together)",
                f"Modbus requests served: {self.modbus_requests}",
            ]
        )


PROGRAMS = {"palletizer": "palletizer.il", "plc-kinematics": "palletizer_plc_kinematics.il"}


def program_text(name: str) -> str:
    """The shipped IL program `name` (a key of PROGRAMS)."""
    path = f"programs/{PROGRAMS[name]}"
    return resources.files("emulator.cell").joinpath(path).read_text("utf-8")


async def run_demo(
    *,
    boxes: int | None,
    speed: float | None,
    progress: bool,
    config: str | None = None,
    program: str = "palletizer",
) -> DemoSummary:
    desc = load_cell(config)
    job = plan_job(desc, boxes=boxes)
    cell = Cell(desc, program=program_text(program), program_file=PROGRAMS[program])
    observer = ArrivalObserver(cell)
    cell.end_services.append(observer)
    runtime = CellRuntime(cell, speed=speed)
    # The HMI polls about once per scan of wall time when paced; free-running, once per
    # DEMO_FREE_POLL_S (a poll costs the process CPU the cell would otherwise scan with).
    scan_s = cell.scan_period_ns / 1e9
    poll_s = DEMO_FREE_POLL_S if speed is None else scan_s / speed
    t0 = time.monotonic()
    async with ModbusServer(cell, host="127.0.0.1", port=0) as server:
        rt = asyncio.create_task(runtime.run(), name="cell-runtime")
        try:
            host, port = server.address
            # wall seconds per simulated second: the HMI's time-outs stretch with a slow pace
            scale = 1.0 if speed is None else max(1.0, 1.0 / speed)
            async with PlcClient(ModbusLink(host=host, port=port), poll_interval_s=poll_s) as plc:
                await plc.home(timeout_s=HOME_TIMEOUT_S * scale)
                homed_ns = cell.now_ns
                bar = ProgressBar() if progress else None
                if program == "plc-kinematics":  # the PLC computes points and frequencies
                    result: JobResult | PlcKinematicsResult = await run_plc_kinematics_job(
                        plc, desc, boxes
                    )
                else:
                    result = await run_job(plc, job, on_progress=bar, time_scale=scale)
                job_ns = cell.now_ns - homed_ns
        finally:
            rt.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await rt
    wall = time.monotonic() - t0
    n = len(job.boxes)
    place_err = dict.fromkeys(AXES, 0.0)
    for placement, box in zip(cell.placements, job.boxes, strict=False):
        q = box.point("Q").joints.as_tuple()
        for i, a in enumerate(AXES):
            place_err[a] = max(place_err[a], abs(placement.command_pls[i] - q[i]))
    return DemoSummary(
        boxes_planned=n,
        boxes_placed=result.boxes_placed_plc,
        boxes_put_down=len(cell.placements),
        homing_s=homed_ns / 1e9,
        job_s=job_ns / 1e9,
        cycle_s_per_box=job_ns / 1e9 / n if n else 0.0,
        wall_s=wall,
        sim_per_wall=cell.now_ns / 1e9 / wall if wall > 0 else 0.0,
        largest_error_pls=dict(observer.largest_error_pls),
        largest_place_error_pls=place_err,
        largest_arrival_spread_ms=observer.largest_spread_ns / 1e6,
        scan_period_ms=cell.scan_period_ns / 1e6,
        inp_window_pls=max(d.params.pa10 for d in cell.drives.values()),
        speed="max" if speed is None else f"{speed:g}x",
        modbus_requests=server.requests_served,
    )


def demo_main(
    *,
    boxes: int | None,
    speed: float | None,
    as_json: bool,
    config: str | None = None,
    program: str = "palletizer",
) -> int:
    with asyncio.Runner(loop_factory=precise_event_loop) as runner:
        summary = runner.run(
            run_demo(boxes=boxes, speed=speed, progress=not as_json, config=config, program=program)
        )
    if as_json:
        data: dict[str, Any] = asdict(summary)
        json.dump(data, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(summary.to_text())
    ok = summary.boxes_placed == summary.boxes_planned
    return 0 if ok else 1
