"""palletizer_plc_kinematics.il: the PLC computes eq. 1, eqs. 2-9 and eqs. 17-18 in FX3U
single-precision float; its pulse targets and frequencies must be the HMI planning core's
(hmi.plan.plan_job, double precision) for every box, and a job must run end to end on it."""

from __future__ import annotations

import asyncio
import re
import struct
from importlib import resources

import pytest

from emulator.cell import Cell
from hmi.client import PlcClient, PlcStatus
from hmi.links import LockstepLink
from hmi.plan import plan_job
from hmi.plc_kinematics_job import run_plc_kinematics_job
from protocols import contract
from protocols import contract_plc_kinematics as kc

FILE = "palletizer_plc_kinematics.il"


def program() -> str:
    return resources.files("emulator.cell").joinpath(f"programs/{FILE}").read_text("utf-8")


def single(x: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


def setup_registers(cell: Cell) -> None:
    """What hmi.plc_kinematics_job.send_setup writes, straight into device memory."""
    mem, t, p = cell.cpu.memory, cell.desc.teach, cell.desc.pallet
    values = [v for pt in (t.start, t.pick, t.place_first) for v in (pt.x_pls, pt.y_pls, pt.z_pls)]
    for k, v in enumerate(values):
        mem.set_s32("D", kc.INDEX["teach_start_x"] + 2 * k, v)
    mem.d[620], mem.d[621], mem.d[622] = p.rows, p.columns, p.layers
    for name, v in (("pallet_lx", p.lx_mm), ("pallet_ly", p.ly_mm), ("pallet_lz", p.lz_mm)):
        lo, hi = struct.unpack("<HH", struct.pack("<f", v))
        mem.d[kc.INDEX[name]], mem.d[kc.INDEX[name] + 1] = lo, hi


def test_the_programs_constants_are_the_default_cells() -> None:
    cell = Cell(program=program(), program_file=FILE)
    d, g = cell.desc, cell.desc.geometry
    consts = {single(float(v)) for v in re.findall(r"\bE(-?[\d.]+)\b", program())}
    for value in (
        g.r_mm, g.rx_mm, g.rz_mm, g.rxy_mm, d.axes.x.div_pls_per_mm, d.axes.y.div_pls_per_rad,
        d.axes.z.div_pls_per_rad, d.axes.w.div_pls_per_rad, d.path.q1_clearance_mm,
        float(d.motion.f_max_hz), float(d.motion.f_min_hz),
    ):  # fmt: skip
        assert single(value) in consts, value
    assert d.path.p1_z_mm == d.path.q1_z_mm == -250.0 and single(-250.0) in consts


def test_all_27_boxes_pulse_targets_equal_the_hmi_plan() -> None:
    cell = Cell(program=program(), program_file=FILE)
    job = plan_job(cell.desc)
    setup_registers(cell)
    mem = cell.cpu.memory
    worst = 0
    for box in job.boxes:
        for k, name in enumerate(kc.POINTS):
            mem.d[kc.INDEX["box_number"]], mem.d[kc.INDEX["point_index"]] = box.number, k
            mem.m[kc.INDEX["cmd_move_point"]] = 1
            cell.step(1)
            assert mem.m[kc.INDEX["cmd_move_point"]] == 0  # taken
            got = tuple(mem.get_s32("D", contract.INDEX[f"target_{a}"]) for a in contract.AXES)
            want = box.point(name).joints.as_tuple()
            worst = max(worst, *(abs(g - w) for g, w in zip(got, want, strict=True)))
    # measured: single precision never moves a pulse for the default cell (162 points x 4)
    assert worst == 0
    assert mem.m[8067] == 0 and mem.m[40] == 0  # no operation error on the way


def test_an_unreachable_point_is_an_operation_error_and_no_move() -> None:
    cell = Cell(program=program(), program_file=FILE)
    setup_registers(cell)
    mem = cell.cpu.memory
    mem.d[kc.INDEX["pallet_lz"]], mem.d[kc.INDEX["pallet_lz"] + 1] = struct.unpack(
        "<HH", struct.pack("<f", 5000.0)
    )  # layer 3 at z + 10 m: beyond the arm (eq. 4's asin domain)
    mem.d[kc.INDEX["box_number"]], mem.d[kc.INDEX["point_index"]] = 27, 5
    mem.m[kc.INDEX["cmd_move_point"]] = 1
    cell.step(2)
    assert mem.m[40] == 1 and mem.d[30] & (1 << kc.ALARM_OPERATION_ERROR_BIT)
    assert mem.d[8067] == 6706 and mem.m[17] == 0 and mem.m[22] == 0


@pytest.mark.parametrize("box", [0, 28])
def test_a_box_number_outside_the_pattern_is_refused(box: int) -> None:
    cell = Cell(program=program(), program_file=FILE)
    setup_registers(cell)
    mem = cell.cpu.memory
    mem.d[kc.INDEX["box_number"]], mem.d[kc.INDEX["point_index"]] = box, 5
    mem.m[kc.INDEX["cmd_move_point"]] = 1
    cell.step(2)
    assert mem.m[40] == 1 and mem.m[17] == 0 and mem.m[22] == 0


def _run(boxes: int) -> None:
    cell = Cell(program=program(), program_file=FILE)
    job = plan_job(cell.desc, boxes=boxes)
    mem = cell.cpu.memory
    freq_mismatch: list[tuple[int, int]] = []

    def on_move(box: int, segment: int, st: PlcStatus) -> None:
        plan = job.boxes[box - 1].segments[segment - 1]
        got = tuple(mem.get_s32("D", contract.INDEX[f"freq_{a}"]) for a in contract.AXES)
        want = tuple(plan.move.freq_hz(a) for a in contract.AXES)
        if got != want:
            freq_mismatch.append((box, segment))
        assert st.positions_pls == plan.move.target_pls, (box, segment)

    async def main() -> int:
        async with PlcClient(LockstepLink(cell)) as plc:
            await plc.home()
            result = await run_plc_kinematics_job(plc, cell.desc, boxes, on_move=on_move)
            assert result.moves == 10 * boxes
            return result.boxes_placed_plc

    assert asyncio.run(main()) == boxes
    assert [p.box for p in cell.placements] == list(range(1, boxes + 1))
    assert freq_mismatch == []  # eq. 18's whole-Hz choice agrees with hmi.linkage here


def test_a_two_box_job_runs_end_to_end_in_lockstep() -> None:
    _run(2)


@pytest.mark.slow  # ~30-90 s: scripts/test --runslow
def test_the_27_box_job_runs_end_to_end_in_lockstep() -> None:
    _run(27)


def test_the_extra_contract_is_separate_and_used_by_the_program() -> None:
    base = {e.device for e in contract.ENTRIES}
    words = set(
        re.findall(r"\b[A-Z]+\d+\b", "\n".join(ln.split(";")[0] for ln in program().splitlines()))
    )
    for entry in kc.ENTRIES:
        assert entry.device not in base, entry.name
        assert entry.device in words, entry.name
    shipped = resources.files("emulator.cell").joinpath("programs/palletizer.il").read_text()
    assert not any(re.search(rf"\b{e.device}\b", shipped) for e in kc.ENTRIES if e.device != "M40")
