"""The box cycle of palletizer_plc_kinematics.il (cmd_place_box): the PLC runs a box's ten
segments and the gripper itself, and ends the cycle, saying why, on a stop, a refusal or a
gripper that does not answer (protocols/contract_plc_kinematics.py, CYCLE_RESULTS)."""

from __future__ import annotations

import asyncio
from importlib import resources

import pytest

from cellspec.loader import loads_cell
from emulator.cell import Cell
from hmi.client import PlcClient
from hmi.errors import HmiError, PlcRefusedError
from hmi.links import LockstepLink
from hmi.plc_kinematics_job import move_to_point, place_box, send_setup, start_cycle, wait_cycle
from protocols import contract
from protocols import contract_plc_kinematics as kc
from tests.helpers.cell import cell_text

FILE = "palletizer_plc_kinematics.il"
PROGRAM = resources.files("emulator.cell").joinpath(f"programs/{FILE}").read_text("utf-8")


def _cell(extra: str = "") -> Cell:
    return Cell(
        loads_cell(cell_text(extra=extra), file="<test cell>"), program=PROGRAM, program_file=FILE
    )


def _cycle(cell: Cell) -> dict[str, int]:
    return {e.name: cell.cpu.memory.d[e.ref.index] for e in kc.CYCLE}


async def _ready(plc: PlcClient, cell: Cell) -> None:
    await plc.home()
    await send_setup(plc, cell.desc)
    await move_to_point(plc, 1, "P")


def test_a_stop_in_mid_cycle_ends_it_and_says_where() -> None:
    cell = _cell()

    async def main() -> None:
        async with PlcClient(LockstepLink(cell)) as plc:
            await _ready(plc, cell)
            started = await start_cycle(plc, 1)
            while _cycle(cell)["cycle_segment"] < 3:
                await plc.link.sleep(0.05)
            await plc.stop()
            with pytest.raises(HmiError, match=r"box 1 stopped in segment 3: stopped: a stop"):
                await wait_cycle(plc, 1, started)

    asyncio.run(main())
    c = _cycle(cell)
    assert c["cycle_result"] == 3 and c["cycle_segment"] == 3 and c["cycle_box"] == 1
    assert not cell.cpu.memory.m[contract.INDEX["st_moving"]]


def test_a_gripper_that_does_not_close_within_5_s_ends_the_cycle() -> None:
    cell = _cell("[gripper]\nclose_time_ms = 6000\n")

    async def main() -> None:
        async with PlcClient(LockstepLink(cell)) as plc:
            await _ready(plc, cell)
            with pytest.raises(HmiError, match="gripper sensor did not answer"):
                await place_box(plc, 1)

    asyncio.run(main())
    c = _cycle(cell)
    assert c["cycle_result"] == 4 and c["cycle_segment"] == 2  # waiting at P2 for the grip


def test_a_second_start_while_a_cycle_runs_is_refused_and_the_cycle_goes_on() -> None:
    cell = _cell()

    async def main() -> None:
        async with PlcClient(LockstepLink(cell)) as plc:
            await _ready(plc, cell)
            started = await start_cycle(plc, 1)
            while _cycle(cell)["cycle_segment"] < 2:
                await plc.link.sleep(0.05)
            await plc.write_registers(kc.INDEX["box_number"], [5])
            await plc.write_bit(kc.CMD_PLACE_BOX.device, True)
            await plc.link.sleep(0.01)
            assert (await plc.status()).alarm_code & (1 << 9)  # command refused: busy
            await wait_cycle(plc, 1, started)

    asyncio.run(main())
    c = _cycle(cell)
    assert c["cycle_result"] == 2 and c["cycle_box"] == 1 and c["cycles_started"] == 1
    assert [p.box for p in cell.placements] == [1]


def test_a_cycle_before_homing_is_refused_by_its_first_move() -> None:
    cell = _cell()

    async def main() -> None:
        async with PlcClient(LockstepLink(cell)) as plc:
            await send_setup(plc, cell.desc)
            with pytest.raises(PlcRefusedError, match="not homed"):
                await place_box(plc, 1)

    asyncio.run(main())
    assert _cycle(cell)["cycle_result"] == 3 and cell.placements == []
