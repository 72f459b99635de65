"""`palletizer scenario FILE... [--junit OUT.xml] [--trace OUT.vcd] [--csv OUT.csv]
[--plot OUT.png]`: run scenario files in virtual time, report per expectation.

Exit status: 0 when every expectation of every file was met, 1 when one failed, 2 for a bad
scenario file (the message names the file, line, key and rule).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from palletizer.hil.faults import fault_table_text
from palletizer.hil.scenario_file import load_scenario
from palletizer.hil.scenario_run import ScenarioResult, junit_xml, run_scenario
from palletizer.hil.trace_files import plot_png, write_csv, write_vcd


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = "faults (fault = NAME, axis = A where it takes one):\n" + fault_table_text()
    p.add_argument(
        "files",
        nargs="+",
        type=Path,
        metavar="FILE",
        help="scenario TOML files (see examples/scenarios/)",
    )
    p.add_argument(
        "--junit",
        type=Path,
        default=None,
        metavar="OUT.xml",
        help="also write JUnit XML (one testcase per expectation)",
    )
    p.add_argument(
        "--trace",
        type=Path,
        default=None,
        metavar="OUT.vcd",
        help="write the recorded signals as VCD (several files: OUT.<n>.vcd)",
    )
    p.add_argument(
        "--csv",
        type=Path,
        default=None,
        metavar="OUT.csv",
        help="write the recorded signals as CSV, one row per scan",
    )
    p.add_argument(
        "--plot",
        type=Path,
        default=None,
        metavar="OUT.png",
        help="plot positions, speeds and bits against time, alarms shaded",
    )
    p.add_argument(
        "--signals",
        default="",
        metavar="A,B,...",
        help="extra signals to record (names as in `palletizer trace --help`)",
    )


def _numbered(path: Path | None, n: int, total: int) -> Path | None:
    if path is None or total == 1:
        return path
    return path.with_suffix(f".{n}{path.suffix}")


def run_scenarios(args: argparse.Namespace) -> int:
    scenarios = [load_scenario(f) for f in args.files]  # every file checked before any runs
    extra = tuple(s for s in args.signals.split(",") if s.strip())
    results: list[ScenarioResult] = []
    for n, scenario in enumerate(scenarios):
        result = run_scenario(scenario, extra_signals=extra)
        results.append(result)
        sys.stdout.write(result.report())
        total = len(scenarios)
        for path, write in ((args.trace, write_vcd), (args.csv, write_csv), (args.plot, None)):
            out = _numbered(path, n, total)
            if out is None:
                continue
            if write is None:
                plot_png(result.trace, out, title=scenario.name)
            else:
                write(result.trace, out)
            print(f"  wrote {out}")
    if args.junit is not None:
        args.junit.write_text(junit_xml(results), encoding="utf-8")
        print(f"JUnit XML written to {args.junit}")
    return 0 if all(r.passed for r in results) else 1
