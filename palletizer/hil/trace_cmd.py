"""`palletizer trace --signals A,B,... --vcd FILE (--job [--boxes N] | --scenario FILE)`:
record signals of the virtual cell while it runs a pallet job (homing, then the planned
path, in lockstep) or a scenario, and write them as VCD, CSV and/or a PNG plot.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

from cellspec.loader import load_cell
from emulator.cell import Cell
from hmi.client import PlcClient
from hmi.job import run_job
from hmi.links import LockstepLink
from hmi.plan import plan_job
from palletizer.args import boxes
from palletizer.hil.scenario_file import load_scenario
from palletizer.hil.scenario_run import run_scenario
from palletizer.hil.signals import AXIS_KINDS, GROUPS, SignalError, parse_signals
from palletizer.hil.trace import Trace
from palletizer.hil.trace_files import plot_png, write_csv, write_vcd

SIGNAL_HELP = (
    "comma-separated: devices (X014, Y010, M20, D30, D8340:32), contract names (st_homed, "
    f"alarm_code, position_x), per axis ({', '.join(k + ':x' for k in AXIS_KINDS)}; x y z "
    f"w), tool, groups ({', '.join(GROUPS)})"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--signals", required=True, metavar="A,B,...", help=SIGNAL_HELP)
    what = p.add_mutually_exclusive_group()
    what.add_argument(
        "--job", action="store_true", help="home, then run the pallet job (the default)"
    )
    what.add_argument(
        "--scenario", type=Path, default=None, metavar="FILE", help="run a scenario file instead"
    )
    p.add_argument("--boxes", type=boxes, default=1, help="boxes of the job (default 1)")
    p.add_argument("--config", type=Path, default=None, help="cell description TOML (job)")
    p.add_argument("--vcd", type=Path, default=None, metavar="FILE", help="write VCD")
    p.add_argument("--csv", type=Path, default=None, metavar="FILE", help="write CSV")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE.png", help="write a plot")


def _job_trace(config: Path | None, n_boxes: int, names: list[str]) -> Trace:
    """Home and run the job with the HMI's own job runner over the in-process lockstep link,
    sampling the signals at the END of every scan."""
    desc = load_cell(config)
    job = plan_job(desc, boxes=n_boxes)
    cell = Cell(desc)
    trace = Trace(cell, names)
    trace.sample()
    trace.attach()

    async def drive() -> None:
        async with PlcClient(LockstepLink(cell), settle_fraction=0.9) as plc:
            await plc.home()
            await run_job(plc, job)

    asyncio.run(drive())
    trace.detach()
    return trace


def run_trace(args: argparse.Namespace) -> int:
    names = [s for s in args.signals.split(",") if s.strip()]
    parse_signals(names)  # refuse a bad name before running anything
    if args.vcd is None and args.csv is None and args.plot is None:
        raise SignalError("nothing to write: give --vcd FILE, --csv FILE and/or --plot FILE")
    if args.scenario is not None:
        result = run_scenario(load_scenario(args.scenario), extra_signals=tuple(names))
        sys.stdout.write(result.report())
        trace = result.trace
        keep = [s.name for s in parse_signals(names)]
        trace.signals = [s for s in trace.signals if s.name in keep]
        title = result.scenario.name
    else:
        trace = _job_trace(args.config, args.boxes, names)
        title = f"{args.boxes}-box job"
    if args.vcd is not None:
        write_vcd(trace, args.vcd, comment=title)
    if args.csv is not None:
        write_csv(trace, args.csv)
    if args.plot is not None:
        plot_png(trace, args.plot, title=title)
    written = ", ".join(str(p) for p in (args.vcd, args.csv, args.plot) if p is not None)
    print(
        f"trace of {len(trace.signals)} signals over {trace.end_ns / 1e9:.3f} s of virtual "
        f"time ({len(trace.times_ns)} samples) written to {written}"
    )
    return 0
