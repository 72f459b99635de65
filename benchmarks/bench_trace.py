"""What recording a trace costs: the same homing run (from the QUICK start, ~11.6 s of virtual
time) plain, with a small trace and with the plugin's default set, as ratios to the plain run
measured in the same process (the machines are shared: only ratios mean anything).

    python benchmarks/bench_trace.py [--repeat N]
"""

from __future__ import annotations

import argparse
import json
import time
from importlib import resources

from cellspec.loader import loads_cell
from emulator.cell import Cell
from palletizer.hil.bench import DEFAULT_SIGNALS
from palletizer.hil.trace import Trace
from protocols import contract

START = "\n[start]\nx_mm = 1000.0\ny_deg = 4.0\nz_deg = 2.5\nw_deg = 6.0\n"


def home(signals: tuple[str, ...] | None) -> tuple[float, int]:
    text = resources.files("cellspec").joinpath("data", "cell.toml").read_text("utf-8")
    cell = Cell(loads_cell(text + START, file="<bench>"))
    trace = Trace(cell, signals) if signals else None
    homed = contract.INDEX["st_homed"]
    cell.memory.m[contract.INDEX["cmd_home"]] = 1
    t0 = time.perf_counter()
    while not cell.memory.m[homed]:
        cell.step(1)
        if trace is not None:
            trace.sample()
    return time.perf_counter() - t0, cell.scans


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    cases = {
        "plain": None,
        "3 signals": ("st_homed", "freq:x", "enc:x"),
        f"default ({len(DEFAULT_SIGNALS)} names)": DEFAULT_SIGNALS,
    }
    best: dict[str, float] = {}
    scans = 0
    for _ in range(args.repeat):
        for name, signals in cases.items():
            wall, scans = home(signals)
            best[name] = min(best.get(name, wall), wall)
    base = best["plain"]
    print(
        json.dumps(
            {
                "scans": scans,
                "plain_us_per_scan": round(base / scans * 1e6, 1),
                "ratio_to_plain": {k: round(v / base, 2) for k, v in best.items()},
            }
        )
    )


if __name__ == "__main__":
    main()
