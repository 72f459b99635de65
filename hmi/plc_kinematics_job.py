"""A pallet job on `palletizer_plc_kinematics.il`, the paper's architecture: the HMI sends only
the taught points, the pallet pattern and the box number; the PLC computes the pulses and the
linked frequencies and runs each box's point-set path itself, gripper included
(protocols/contract_plc_kinematics.py: cmd_place_box and the cycle registers D632-D635).

`move_to_point` is the single-step form (one point of one box, cmd_move_point), used for the
approach to P before the first box.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass

from cellspec.description import CellDescription
from hmi.client import PlcClient, PlcStatus
from hmi.errors import HmiError, HmiTimeoutError, PlcAlarmError, PlcRefusedError
from protocols import contract_plc_kinematics as kc
from protocols.contract import STATUS_BITS_FIRST_M, STOPS_MOTION_MASK

MOVE_TIMEOUT_S = 60.0
CYCLE_TIMEOUT_S = 600.0  # ten moves and the gripper; the 27-box cycles take 5-10 s each
_M18_BIT = kc.CMD_MOVE_POINT.ref.index - STATUS_BITS_FIRST_M


def float_words(value: float) -> list[int]:
    """An FX3U single in two registers, low word first."""
    lo, hi = struct.unpack("<HH", struct.pack("<f", value))
    return [lo, hi]


def _words32(v: int) -> list[int]:
    return [v & 0xFFFF, (v >> 16) & 0xFFFF]


async def send_setup(plc: PlcClient, cell: CellDescription) -> None:
    """Write the taught points and the pallet pattern (D600-D629)."""
    t, p = cell.teach, cell.pallet
    taught: list[int] = []
    for point in (t.start, t.pick, t.place_first):
        for v in (point.x_pls, point.y_pls, point.z_pls):
            taught += _words32(v)
    await plc.write_registers(kc.INDEX["teach_start_x"], taught)
    await plc.write_registers(kc.INDEX["pallet_rows"], [p.rows, p.columns, p.layers, 0])
    pitches = float_words(p.lx_mm) + float_words(p.ly_mm) + float_words(p.lz_mm)
    await plc.write_registers(kc.INDEX["pallet_lx"], pitches)


async def move_to_point(plc: PlcClient, box: int, point: str) -> PlcStatus:
    """Box number and point index, then M18: the PLC plans and runs the linked move."""
    await plc.write_registers(kc.INDEX["box_number"], [box, kc.POINTS.index(point)])
    await plc.command_bit(kc.CMD_MOVE_POINT.device)
    st = await plc.wait_for(
        lambda s: (
            not (s.bits >> _M18_BIT) & 1 and s.flag("st_move_done") and not s.flag("st_moving")
        ),
        what=f"box {box} point {point}",
        timeout_s=MOVE_TIMEOUT_S,
    )
    if st.positions_pls != st.targets_pls:
        raise HmiError(f"box {box} {point}: stopped at {st.positions_pls}, not {st.targets_pls}")
    return st


async def _cycle_words(plc: PlcClient) -> list[int]:
    return await plc.read_registers(kc.INDEX["cycle_segment"], len(kc.CYCLE))


async def start_cycle(plc: PlcClient, box: int) -> int:
    """Write the box number and cmd_place_box; returns the cycle count before the start, for
    `wait_cycle`."""
    started = (await _cycle_words(plc))[3]
    await plc.write_registers(kc.INDEX["box_number"], [box])
    await plc.write_bit(kc.CMD_PLACE_BOX.device, True)
    return started


async def wait_cycle(
    plc: PlcClient, box: int, started: int, *, timeout_s: float = CYCLE_TIMEOUT_S
) -> PlcStatus:
    """Wait until the cycle `start_cycle` started has ended. Raises `PlcAlarmError` on a fault,
    `PlcRefusedError` when a move of the cycle was refused, `HmiError` naming the segment when
    the cycle stopped otherwise, `HmiTimeoutError`."""
    link = plc.link
    deadline = link.now_s() + timeout_s
    while True:
        segment, result, _box, count = await _cycle_words(plc)
        if count != started and result != kc.CYCLE_RUNNING:
            st = await plc.status()
            if result == kc.CYCLE_DONE:
                return st
            where = f"box {box}, segment {segment}"
            if st.alarm_code & STOPS_MOTION_MASK:
                raise PlcAlarmError(st.alarm_code, where)
            if result == kc.CYCLE_STOPPED and st.alarm_code:
                raise PlcRefusedError(st.alarm_code, where)
            raise HmiError(f"box {box} stopped in segment {segment}: {kc.CYCLE_RESULTS[result]}")
        if link.now_s() > deadline:
            raise HmiTimeoutError(f"box {box} did not finish within {timeout_s:.1f} s")
        await link.sleep(plc.poll_interval_s)


async def place_box(plc: PlcClient, box: int, *, timeout_s: float = CYCLE_TIMEOUT_S) -> PlcStatus:
    """One PLC cycle: box `box`'s ten segments, gripper included."""
    started = await start_cycle(plc, box)
    return await wait_cycle(plc, box, started, timeout_s=timeout_s)


@dataclass(slots=True)
class PlcKinematicsResult:
    boxes_placed_plc: int = 0
    cycles: int = 0


async def run_plc_kinematics_job(
    plc: PlcClient,
    cell: CellDescription,
    boxes: int | None = None,
    *,
    on_box: Callable[[int, PlcStatus], None] | None = None,
) -> PlcKinematicsResult:
    """Home must be done. Approach P, then one PLC cycle per box. `on_box(box, status)` after
    each box's cycle."""
    count = cell.pallet.count if boxes is None else boxes
    result = PlcKinematicsResult()
    await send_setup(plc, cell)
    await plc.clear_box_count()
    await move_to_point(plc, 1, "P")
    for box in range(1, count + 1):
        st = await place_box(plc, box)
        result.cycles += 1
        if on_box is not None:
            on_box(box, st)
    result.boxes_placed_plc = (await plc.status()).boxes_placed
    return result
