"""PlcClient and run_job against the real cell, in-process, over a real loopback Modbus socket.

As `palletizer demo` wires it: Cell + CellRuntime (free-running) + ModbusServer on 127.0.0.1
port 0, and the HMI's PlcClient connected to it like any client. No Modbus mocks. An END
service of our own counts the move commands the PLC received: M11 (cmd_move, the register
contract) rising at END, seen right after the server's END service applied the write.

Expected values come from the cell description (cellspec/data/cell.toml, read with tomllib),
the paper's path (section 1.1: P→P1→P2→P1→P→Q2→Q1→Q→Q1→Q2→P) and the alarm table of the
register contract, not from the HMI's own output.
"""

from __future__ import annotations

import asyncio
import contextlib
import tomllib
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from fractions import Fraction
from importlib import resources
from typing import Any

import pytest

from cellspec.loader import load_cell
from emulator.cell import Cell
from hmi.client import ConnectionLostError, PlcAlarmError, PlcClient, Pulses4
from hmi.job import Progress, run_job
from hmi.links import ModbusLink
from hmi.plan import plan_job
from protocols.modbus_server import ModbusServer
from protocols.pacing import CellRuntime

CMD_MOVE_M = 11  # M11: cmd_move (docs/register-map.md)
BOXES_PLACED_D = 500  # D500: boxes placed (latched)
PAPER_CYCLE = ["P1", "P2", "P1", "P", "Q2", "Q1", "Q", "Q1", "Q2", "P"]  # paper section 1.1
HANG_GUARD_S = 60.0  # only so a broken build fails instead of hanging; not a timing assertion

CELL_TOML: dict[str, Any] = tomllib.loads(
    resources.files("cellspec").joinpath("data/cell.toml").read_text("utf-8")
)


def wrist_follows(y_pls: int) -> int:
    """w = −θ2·w_div with θ2 = y/y_div: w/y = −(30/50) from the reducer ratios (cell.toml),
    rounded to the nearest pulse, halves away from zero."""
    axes = CELL_TOML["axes"]
    w = (
        Fraction(-y_pls)
        * Fraction(axes["w"]["reducer_ratio"])
        / Fraction(axes["y"]["reducer_ratio"])
    )
    whole = int(abs(w) + Fraction(1, 2))
    return whole if w >= 0 else -whole


def taught(name: str) -> Pulses4:
    t = CELL_TOML["teach"][name]
    return (t["x_pls"], t["y_pls"], t["z_pls"], wrist_follows(t["y_pls"]))


@dataclass(slots=True)
class MoveCommandCounter:
    """END service: counts cmd_move (M11) rising edges; `on_move(n)` runs at the n-th."""

    cell: Cell
    on_move: Callable[[int], None] | None = None
    count: int = 0
    _was_on: bool = field(default=False, init=False)

    def __call__(self) -> None:
        on = bool(self.cell.memory.m[CMD_MOVE_M])
        if on and not self._was_on:
            self.count += 1
            if self.on_move is not None:
                self.on_move(self.count)
        self._was_on = on


@dataclass(slots=True)
class Rig:
    cell: Cell
    server: ModbusServer
    moves_received: MoveCommandCounter

    @property
    def port(self) -> int:
        return self.server.address[1]


@contextlib.asynccontextmanager
async def running_cell() -> AsyncIterator[Rig]:
    cell = Cell(load_cell())
    runtime = CellRuntime(cell, speed=None)
    async with ModbusServer(cell, host="127.0.0.1", port=0) as server:
        counter = MoveCommandCounter(cell)
        cell.end_services.append(counter)  # after the server's service: sees M11 as written
        task = asyncio.create_task(runtime.run(), name="cell-runtime")
        try:
            yield Rig(cell, server, counter)
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task


class CountingClient(PlcClient):
    """The real client; counts the linked moves the HMI issues (one `move` call each)."""

    def __init__(self, *, port: int) -> None:
        super().__init__(ModbusLink(port=port))
        self.moves_issued = 0

    async def move(self, targets: Pulses4, freqs_hz: Pulses4, **kwargs: Any) -> Any:
        self.moves_issued += 1
        return await super().move(targets, freqs_hz, **kwargs)


async def scans_pass(cell: Cell, scans: int) -> None:
    """Let the free-running cell run at least `scans` more scans."""
    target = cell.scans + scans
    while cell.scans < target:
        await asyncio.sleep(0.001)


async def test_run_job_arrives_at_every_planned_pulse_coordinate() -> None:
    job = plan_job(load_cell(), boxes=2)
    async with running_cell() as rig, PlcClient(ModbusLink(port=rig.port)) as plc:
        homed = await asyncio.wait_for(plc.home(), HANG_GUARD_S)
        assert homed.positions_pls == (0, 0, 0, 0)  # DSZR clears the current values
        result = await asyncio.wait_for(run_job(plc, job), HANG_GUARD_S)
        d500 = await plc.read_registers(BOXES_PLACED_D, 1)
    planned = [
        (box.number, seg.end, box.point(seg.end).joints.as_tuple())
        for box in job.boxes
        for seg in box.segments
    ]
    assert result.arrivals == planned
    for n in (1, 2):
        assert [label for b, label, _ in result.arrivals if b == n] == PAPER_CYCLE
    arrived = {(b, label): pls for b, label, pls in result.arrivals}
    # Taught points arrive exactly as taught (cell.toml), w following y.
    for n in (1, 2):
        assert arrived[n, "P"] == taught("start")
        assert arrived[n, "P2"] == taught("pick")
    assert arrived[1, "Q"] == taught("place_first")
    # eq. 1: box 2 is l_y further in −y, same x and z distance coordinates → its Q differs
    assert arrived[2, "Q"] != arrived[1, "Q"]
    # approach from the origin to P, then ten moves per box; the PLC saw each exactly once
    assert result.moves == 1 + 2 * 10
    assert rig.moves_received.count == result.moves
    assert result.boxes_placed_plc == 2 and d500 == [2]
    assert [p.box for p in rig.cell.placements] == [1, 2]


@pytest.mark.parametrize(
    ("fault", "alarm_text"),
    [("block-x", "x drive alarm"), ("estop", "emergency stop")],
)
async def test_an_alarm_mid_job_stops_it_and_no_move_is_sent_twice(
    fault: str, alarm_text: str
) -> None:
    job = plan_job(load_cell(), boxes=2)
    progress: list[Progress] = []
    async with running_cell() as rig:
        cell = rig.cell

        def inject(n: int) -> None:
            if n == 2:  # the 2nd move, P→P1: x retracts (paper section 1.1)
                if fault == "block-x":
                    cell.drives["x"].set_blocked(True)
                else:
                    cell.press_estop()

        async with CountingClient(port=rig.port) as plc:
            await asyncio.wait_for(plc.home(), HANG_GUARD_S)
            rig.moves_received.on_move = inject
            with pytest.raises(PlcAlarmError) as caught:
                await asyncio.wait_for(run_job(plc, job, on_progress=progress.append), 60)
            issued = plc.moves_issued
            await scans_pass(cell, 2000)  # 2 s of virtual time: nothing else arrives
            status = await plc.status()
    message = str(caught.value)
    assert alarm_text in message and "D30 = 0x" in message
    assert alarm_text in _alarm_names(caught.value.code)
    assert issued == 2
    assert rig.moves_received.count == issued
    print(_alarm_names(caught.value.code), _alarm_names(status.alarm_code))
    assert status.alarm and alarm_text in _alarm_names(status.alarm_code)  # latched until reset
    assert [p.label for p in progress] == ["→P", "P→P1"]
    assert cell.placements == []


def _alarm_names(code: int) -> list[str]:
    """D30's bits per docs/register-map.md (bit 0 x drive … bit 6 emergency stop)."""
    table = {0: "x drive alarm", 1: "y drive alarm", 2: "z drive alarm", 3: "w drive alarm",
             4: "limit switch hit outside homing", 5: "move refused: not homed",
             6: "emergency stop", 7: "positioning instruction ended abnormally",
             8: "FX2N-1PG error"}  # fmt: skip
    return [text for bit, text in table.items() if code >> bit & 1]


async def test_a_move_before_homing_is_refused_by_the_plc_and_reset_clears_it() -> None:
    async with running_cell() as rig, PlcClient(ModbusLink(port=rig.port)) as plc:
        before = await plc.status()
        assert not before.homed and not before.alarm
        with pytest.raises(PlcAlarmError, match="move refused: not homed"):
            await asyncio.wait_for(
                plc.move((1000, 0, 0, 0), (1000, 0, 0, 0), timeout_s=5.0), HANG_GUARD_S
            )
        after = await plc.status()
        assert after.alarm and _alarm_names(after.alarm_code) == ["move refused: not homed"]
        assert "move refused: not homed" in after.describe()
        assert rig.moves_received.count == 1
        cleared = await asyncio.wait_for(plc.reset(), HANG_GUARD_S)
        assert not cleared.alarm and cleared.alarm_code == 0
        assert after.positions_pls == cleared.positions_pls  # nothing moved


async def test_the_server_going_away_mid_job_raises_connection_lost() -> None:
    job = plan_job(load_cell(), boxes=1)
    cell = Cell(load_cell())
    runtime = CellRuntime(cell, speed=None)
    server = ModbusServer(cell, host="127.0.0.1", port=0)
    await server.__aenter__()
    counter = MoveCommandCounter(cell)
    cell.end_services.append(counter)
    rt = asyncio.create_task(runtime.run(), name="cell-runtime")
    try:
        port = server.address[1]
        async with PlcClient(ModbusLink(port=port, timeout_s=1.0)) as plc:
            await asyncio.wait_for(plc.home(), HANG_GUARD_S)
            job_task = asyncio.create_task(run_job(plc, job))
            while counter.count < 3 and not job_task.done():
                await asyncio.sleep(0.005)
            await server.__aexit__(None, None, None)  # listening socket and connections closed
            with pytest.raises(ConnectionLostError) as caught:
                await asyncio.wait_for(job_task, HANG_GUARD_S)
    finally:
        rt.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await rt
    assert f"127.0.0.1:{port}" in str(caught.value)
