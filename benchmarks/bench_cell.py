"""The 27-box job in free-running mode: simulated vs wall seconds, scans per second, a profile.

    python benchmarks/bench_cell.py            # the whole job, figures and the top of a profile
    python benchmarks/bench_cell.py --boxes 3  # a shorter job
    python benchmarks/bench_cell.py --no-profile

Driven by the HMI's job runner over an in-process lockstep link (benchmarks/lockstep_job.py);
the exactness check (every box at its pulse coordinate, encoder within PA10) runs as well, so
the figure is for the exact model, not a shortcut.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time

from lockstep_job import run_lockstep_job

from cellspec.loader import load_cell
from emulator.cell import Cell


def run(boxes: int | None) -> dict[str, float]:
    cell = Cell(load_cell())
    t0 = time.perf_counter()
    job = run_lockstep_job(cell, boxes)
    wall = time.perf_counter() - t0
    sim = cell.now_ns / 1e9
    return {
        "boxes": len(cell.placements),
        "homing_sim_s": job.homing_sim_s,
        "sim_s": sim,
        "wall_s": wall,
        "ratio": sim / wall,
        "scans_per_s": cell.scans / wall,
        "worst_encoder_error_pls": job.worst_release_error_pls,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--boxes", type=int, default=None, help="boxes (default: the whole pallet)")
    ap.add_argument("--no-profile", action="store_true", help="skip the profile run")
    args = ap.parse_args()
    r = run(args.boxes)
    print(f"boxes placed            {r['boxes']}")
    print(f"simulated time          {r['sim_s']:.3f} s (homing {r['homing_sim_s']:.3f} s)")
    print(f"wall time               {r['wall_s']:.3f} s")
    print(f"simulated / wall        {r['ratio']:.1f}x  (target >= 20x at a 1 ms scan)")
    print(f"scans per wall second   {r['scans_per_s']:.0f}")
    print(f"worst encoder error     {r['worst_encoder_error_pls']:.3f} command pulses at release")
    if not args.no_profile:
        prof = cProfile.Profile()
        prof.runcall(run, 1)
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(12)
        print("\nprofile of a 1-box job (tottime; profiling slows it ~2x):")
        print("\n".join(out.getvalue().splitlines()[4:]))


if __name__ == "__main__":
    main()
