"""A pallet job on `palletizer_plc_kinematics.il`: the HMI sends only the taught points, the
pallet pattern and, per move, the box number and the point; the PLC computes the pulses and
the linked frequencies (protocols/contract_plc_kinematics.py).

The HMI still sequences the ten segments of each box and the gripper (as `hmi.job.run_job`),
and checks after each move that the drives stopped at the targets the PLC computed.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass, field

from cellspec.description import CellDescription
from hmi.client import PlcClient, PlcStatus
from hmi.errors import HmiError
from hmi.path import SEGMENTS
from protocols import contract_plc_kinematics as kc
from protocols.contract import STATUS_BITS_FIRST_M

MOVE_TIMEOUT_S = 60.0
GRIP_TIMEOUT_S = 10.0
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


@dataclass(slots=True)
class PlcKinematicsResult:
    boxes_placed_plc: int = 0
    moves: int = 0
    arrivals: list[tuple[int, str, tuple[int, int, int, int]]] = field(default_factory=list)


async def run_plc_kinematics_job(
    plc: PlcClient,
    cell: CellDescription,
    boxes: int | None = None,
    *,
    on_move: Callable[[int, int, PlcStatus], None] | None = None,
) -> PlcKinematicsResult:
    """Home must be done. Approach P, then every box's ten segments with grip and release.
    `on_move(box, segment, status)` after each segment's move (segment 1..10)."""
    count = cell.pallet.count if boxes is None else boxes
    result = PlcKinematicsResult()
    await send_setup(plc, cell)
    await plc.clear_box_count()
    await move_to_point(plc, 1, "P")
    for box in range(1, count + 1):
        for segment, (_start, end, action) in enumerate(SEGMENTS, start=1):
            st = await move_to_point(plc, box, end)
            if on_move is not None:
                on_move(box, segment, st)
            result.moves += 1
            result.arrivals.append((box, end, st.positions_pls))
            if action == "grip":
                await plc.grip(timeout_s=GRIP_TIMEOUT_S)
            elif action == "release":
                await plc.release(timeout_s=GRIP_TIMEOUT_S)
    result.boxes_placed_plc = (await plc.status()).boxes_placed
    return result
