"""Every benchmark in one command, each printing its own figures:

    python benchmarks/run_all.py           # about 2-3 minutes on a 2-core machine
    python benchmarks/run_all.py --quick   # shorter runs where a benchmark has them

The targets (and whether a run met them) are printed by each benchmark; ratios compare against
a baseline measured in the same run, since these machines are shared and noisy.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run(title: str, argv: list[str]) -> str:
    print(f"\n=== {title}: {' '.join(argv)}", flush=True)
    t0 = time.monotonic()
    out = subprocess.run(argv, capture_output=True, text=True, check=False)
    sys.stdout.write(out.stdout)
    if out.returncode != 0:
        sys.stdout.write(out.stderr)
        print(f"(exit status {out.returncode})")
    print(f"({time.monotonic() - t0:.1f} s)", flush=True)
    return out.stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    args = ap.parse_args()
    py = sys.executable
    quick = ["--quick"] if args.quick else []
    run("kinematics (issue 2)", [py, str(HERE / "bench_kinematics.py"), *quick])
    run("PLC scan", [py, str(HERE / "bench_plc_scan.py")])
    run("cell scan cost in bytecodes (machine-independent)", [py, str(HERE / "bench_scan_cost.py")])
    boxes = ["--boxes", "9"] if args.quick else []
    run("27-box cell job, free-running (issue 3)",
        [py, str(HERE / "bench_cell.py"), "--no-profile", *boxes])  # fmt: skip
    run("Modbus throughput and latency (issue 4)", [py, str(HERE / "bench_modbus.py"), *quick])
    run("MQTT telemetry: cost to the cell, messages/s, broker CPU (issue 10)",
        [py, str(HERE / "bench_mqtt.py"), *quick])  # fmt: skip
    run("trace recording cost (issue 11)", [py, str(HERE / "bench_trace.py")])
    out = run(
        "demo at --speed max (issue 4)",
        [py, "-m", "palletizer.cli", "demo", "--json", *(["--boxes", "9"] if args.quick else [])],
    )
    try:
        summary = json.loads(out)
        print(f"demo: {summary['sim_per_wall']:.1f} simulated s per wall s at --speed max")
    except (json.JSONDecodeError, KeyError):
        print("demo: no JSON summary")


if __name__ == "__main__":
    main()
