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
from emulator.plc.devices import DeviceMemory
from hmi.client import PlcClient
from hmi.links import LockstepLink
from hmi.path import SEGMENTS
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
    assert mem.m[8067] == 0 and mem.m[41] == 0  # no operation error on the way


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
    assert mem.m[41] == 1 and mem.d[30] & (1 << kc.ALARM_OPERATION_ERROR_BIT)
    assert mem.d[8067] == 6706 and mem.m[17] == 0 and mem.m[22] == 0


@pytest.mark.parametrize("box", [0, 28])
def test_a_box_number_outside_the_pattern_is_refused(box: int) -> None:
    cell = Cell(program=program(), program_file=FILE)
    setup_registers(cell)
    mem = cell.cpu.memory
    mem.d[kc.INDEX["box_number"]], mem.d[kc.INDEX["point_index"]] = box, 5
    mem.m[kc.INDEX["cmd_move_point"]] = 1
    cell.step(2)
    assert mem.m[41] == 1 and mem.m[17] == 0 and mem.m[22] == 0


class SegmentRecorder:
    """The cell as LockstepLink steps it, recording from the PLC's own devices each move the
    program starts (its frequencies, when the move is accepted: M17 rises) and where the axes
    stand when it is done (st_move_done rises), with the point index it was going to."""

    def __init__(self, cell: Cell) -> None:
        self.cell = cell
        self.freqs: list[tuple[int, ...]] = []
        self.arrivals: list[tuple[int, tuple[int, ...]]] = []
        self._m17 = self._m23 = 0

    @property
    def memory(self) -> DeviceMemory:
        return self.cell.cpu.memory

    @property
    def now_ns(self) -> int:
        return self.cell.now_ns

    @property
    def scan_period_ns(self) -> int:
        return self.cell.scan_period_ns

    def _s32s(self, prefix: str) -> tuple[int, ...]:
        return tuple(
            self.memory.get_s32("D", contract.INDEX[f"{prefix}_{a}"]) for a in contract.AXES
        )

    def step(self, scans: int = 1) -> None:
        mem = self.memory
        for _ in range(scans):
            self.cell.step(1)
            m17, m23 = mem.m[17], mem.m[contract.INDEX["st_move_done"]]
            if m17 and not self._m17:
                self.freqs.append(self._s32s("freq"))
            if m23 and not self._m23:
                self.arrivals.append((mem.d[kc.INDEX["point_index"]], self._s32s("position")))
            self._m17, self._m23 = m17, m23


def _run(boxes: int) -> None:
    cell = Cell(program=program(), program_file=FILE)
    job = plan_job(cell.desc, boxes=boxes)
    rec = SegmentRecorder(cell)
    placed: list[int] = []

    async def main() -> int:
        async with PlcClient(LockstepLink(rec)) as plc:
            await plc.home()
            result = await run_plc_kinematics_job(
                plc, cell.desc, boxes, on_box=lambda box, st: placed.append(box)
            )
            assert result.cycles == boxes
            return result.boxes_placed_plc

    assert asyncio.run(main()) == boxes
    assert placed == list(range(1, boxes + 1))
    assert [p.box for p in cell.placements] == list(range(1, boxes + 1))
    # after homing: the approach to P, then per box the ten segments the PLC sequenced itself,
    # each at the plan's point with the plan's frequencies
    segments = [seg for box in job.boxes for seg in box.segments]
    want_points = [kc.POINTS.index(end) for _b in job.boxes for _s, end, _a in SEGMENTS]
    assert [k for k, _pos in rec.arrivals[-len(segments) - 1 :]] == [0, *want_points]
    assert [pos for _k, pos in rec.arrivals[-len(segments) :]] == [
        s.move.target_pls for s in segments
    ]
    want_freqs = [tuple(s.move.freq_hz(a) for a in contract.AXES) for s in segments]
    assert rec.freqs[-len(segments) :] == want_freqs  # eq. 18's whole-Hz choice agrees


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
    assert not any(re.search(rf"\b{e.device}\b", shipped) for e in kc.ENTRIES if e.device != "M41")
