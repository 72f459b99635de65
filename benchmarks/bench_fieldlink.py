"""The field link's cost: lockstep speed against the in-process cell, and paced scan lateness.

    python benchmarks/bench_fieldlink.py                  # 27-box job both ways, paced 1x 20 s
    python benchmarks/bench_fieldlink.py --boxes 3        # a shorter job
    python benchmarks/bench_fieldlink.py --paced-minutes 5  # the 5-minute paced run
    python benchmarks/bench_fieldlink.py --no-paced / --no-lockstep
    python benchmarks/bench_fieldlink.py --unix           # the link on a Unix socket, not TCP

Lockstep: the same job (home, then N boxes with the HMI's job runner over hmi.links.LockstepLink) on
the in-process Cell, then with the PLC half here and the field as real `palletizer` service
processes on loopback TCP: five (four drives, the mechanics: one round trip per interval to
the drives, a second to the mechanics only where its answer is not known in advance) and one
(`mechanics --drives x,y,z,w`: one round trip); each must end in the in-process cell's
snapshot hash. Paced: the PLC half at 1x real time against the five services, homing, then
standing; per scan, how late it started against its due wall time (p50/p99/max), after the
same paced loop on the in-process cell (the baseline: what this machine's timers allow).
The machine's other load counts in every figure: compare the ratios of one run.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import statistics
import sys
import tempfile
import time
from array import array
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cellspec.loader import load_cell
from emulator.cell import Cell
from protocols.contract import INDEX
from protocols.fieldlink import DEVICES
from protocols.fieldlink_runtime import LinkedCell
from protocols.pacing import precise_event_loop, run_paced_scans
from tests.helpers.services import ONE_STATION, SEPARATE, field_services, play_job


def _where(unix: bool) -> dict[str, Any]:
    """LinkedCell's address arguments: loopback TCP on a free port, or a Unix socket."""
    return {"path": str(Path(tempfile.mkdtemp()) / "link.sock")} if unix else {}


def lockstep(boxes: int, unix: bool) -> None:
    desc = load_cell()
    cell = Cell(desc)
    t0 = time.perf_counter()
    want = play_job(cell, desc, boxes)
    wall = time.perf_counter() - t0
    sim = cell.now_ns / 1e9
    print(f"in-process cell       {sim:8.3f} s simulated in {wall:7.2f} s: {sim / wall:6.1f}x")
    base = sim / wall
    for name, topology in (("5 services", SEPARATE), ("1 field service", ONE_STATION)):
        linked = LinkedCell(desc, **_where(unix))
        try:
            with field_services(linked.address, topology):
                linked.start(set(DEVICES))
                t0 = time.perf_counter()
                got = play_job(linked, desc, boxes)
                wall = time.perf_counter() - t0
        finally:
            linked.close()
        sim = linked.now_ns / 1e9
        same = "bit-identical" if got == want else f"DIFFERENT hash {got}"
        master = linked.linked.master
        print(
            f"field link, {name:15s} {sim:8.3f} s simulated in {wall:7.2f} s: "
            f"{sim / wall:6.1f}x real time ({base * wall / sim:5.1f}x slower than in-process; "
            f"{wall / linked.scans * 1e6:6.0f} us per interval; {same})\n"
            f"    answers waited for: {master.station_waits / linked.scans:.2f} per interval "
            f"(the mechanics' in {master.mechanics_waits} of {linked.scans} intervals)"
        )


def _lateness(name: str, seconds: float, late_ns: array[int], extra: str = "") -> None:
    late_ms = sorted(v / 1e6 for v in late_ns)
    n = len(late_ms)
    p99 = late_ms[min(n - 1, int(n * 0.99))]
    print(
        f"paced 1x, {seconds:g} s, {name:15s}: {n} scans, lateness p50 "
        f"{statistics.median(late_ms):.3f} ms, p99 {p99:.3f} ms, max {late_ms[-1]:.3f} ms, "
        f"{sum(v > 1.0 for v in late_ms)} over 1 ms (target p99 <= 1 ms){extra}"
    )


def paced(seconds: float, one_station: bool, unix: bool) -> None:
    desc = load_cell()
    # the baseline: the in-process cell paced by the very same loop (what the machine's timers
    # and scheduler allow with no link at all)
    cell = Cell(desc)
    cell.memory.m[INDEX["cmd_home"]] = 1  # homing moves every axis for ~17 s
    base: array[int] = array("q")

    async def step() -> None:
        cell.step(1)

    async def alone() -> None:
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(run_paced_scans(step, 1.0, cell.scan_period_ns, base), seconds)

    precise_event_loop().run_until_complete(alone())
    _lateness("in-process", seconds, base)
    linked = LinkedCell(desc, reply_timeout_s=1.0, **_where(unix))
    topology, name = (ONE_STATION, "1 field service") if one_station else (SEPARATE, "5 services")
    try:
        with field_services(linked.address, topology):
            linked.start(set(DEVICES))
            linked.memory.m[INDEX["cmd_home"]] = 1

            async def soak() -> None:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(linked.linked.run(1.0), seconds)

            linked.loop.run_until_complete(soak())
            deaths = linked.linked.master.deaths
    finally:
        linked.close()
    _lateness(name, seconds, linked.linked.lateness_ns, f"; dead devices {deaths}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--boxes", type=int, default=27, help="boxes in the lockstep job (27)")
    ap.add_argument("--paced-seconds", type=float, default=20.0, help="paced run length (20)")
    ap.add_argument("--paced-minutes", type=float, default=None, help="paced run, minutes")
    ap.add_argument("--no-paced", action="store_true")
    ap.add_argument(
        "--paced-one-station",
        action="store_true",
        help="paced against one field process carrying every device",
    )
    ap.add_argument("--no-lockstep", action="store_true")
    ap.add_argument("--unix", action="store_true", help="the link on a Unix socket (TCP)")
    args = ap.parse_args()
    print(f"field link on {'a Unix socket' if args.unix else 'loopback TCP'}")
    if not args.no_lockstep:
        lockstep(args.boxes, args.unix)
    if not args.no_paced:
        seconds = args.paced_minutes * 60 if args.paced_minutes else args.paced_seconds
        paced(seconds, args.paced_one_station, args.unix)


if __name__ == "__main__":
    main()
