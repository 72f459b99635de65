"""What one scan of the cell costs, counted in CPython bytecodes: a figure that does not depend
on the machine or its load, so two versions can be compared on a noisy shared machine.

    python benchmarks/bench_scan_cost.py            # both phases, by module
    python benchmarks/bench_scan_cost.py --by-function

Two phases of the default cell with the shipped program, 200 scans each: "move" (mid-way
through the first linked four-axis move of the job) and "idle" (homed, at rest). Counting uses
`sys.settrace` opcode events, so this runs ~100x slower than the cell; the wall-clock figure
is bench_cell.py's. On CPython 3.11 a scan's wall time follows its bytecode count at roughly
8-10 ns per bytecode on the machines we use.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any

from cellspec.loader import load_cell
from emulator.cell import Cell
from hmi.client import PlcClient
from hmi.linkage import link
from hmi.links import LockstepLink
from hmi.plan import plan_job
from protocols import contract

SCANS = 200

Tracer = Callable[[FrameType, str, Any], Any]


def phases() -> tuple[Cell, dict[str, dict[str, Any]]]:
    """The cell and a snapshot of each phase."""
    desc = load_cell()
    job = plan_job(desc, boxes=1)
    cell = Cell(desc)
    plc = PlcClient(LockstepLink(cell))
    here = asyncio.run(plc.home()).positions_pls
    idle = cell.snapshot()
    target = job.boxes[0].point("P").joints.as_tuple()
    lm = link(here, target, f_max_hz=desc.motion.f_max_hz, f_min_hz=desc.motion.f_min_hz)
    mem, index = cell.memory, contract.INDEX
    for i, axis in enumerate("xyzw"):
        mem.set_s32("D", index["target_x"] + 2 * i, target[i])
        mem.set_s32("D", index["freq_x"] + 2 * i, lm.freq_hz(axis))
    asyncio.run(plc.command("cmd_move"))
    cell.step(int(lm.duration_s * 250))  # a quarter of the way: every axis at speed
    if not asyncio.run(plc.status()).flag("st_moving"):
        raise SystemExit("the move did not start: the benchmark's set-up is wrong")
    return cell, {"move": cell.snapshot(), "idle": idle}


def count(cell: Cell, snap: dict[str, Any]) -> Counter[tuple[str, str]]:
    """Bytecodes executed over SCANS scans from `snap`, by (module file, function)."""
    cell.restore(snap)
    cell.step(5)  # let the first-scan-after-restore work pass
    counts: Counter[tuple[str, str]] = Counter()

    def local(frame: FrameType, event: str, arg: Any) -> Tracer:
        if event == "opcode":
            counts[(Path(frame.f_code.co_filename).name, frame.f_code.co_name)] += 1
        return local

    def start(frame: FrameType, event: str, arg: Any) -> Tracer:
        frame.f_trace_opcodes = True
        frame.f_trace_lines = False
        return local

    sys.settrace(start)
    try:
        cell.step(SCANS)
    finally:
        sys.settrace(None)
    return counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--by-function", action="store_true", help="list functions, not modules")
    args = ap.parse_args()
    cell, snaps = phases()
    for name, snap in snaps.items():
        counts = count(cell, snap)
        total = sum(counts.values()) / SCANS
        print(f"{name:5s} {total:7.0f} bytecodes per scan")
        shares: Counter[str] = Counter()
        for (file, func), n in counts.items():
            shares[f"{file}:{func}" if args.by_function else file] += n
        for key, n in shares.most_common(25 if args.by_function else None):
            if n / SCANS >= 1:
                print(f"      {n / SCANS:7.0f}  {key}")


if __name__ == "__main__":
    main()
