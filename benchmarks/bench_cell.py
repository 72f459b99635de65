"""The 27-box job in free-running mode: simulated vs wall seconds, scans per second, a profile.

    python benchmarks/bench_cell.py            # the whole job, figures and the top of a profile
    python benchmarks/bench_cell.py --boxes 3  # a shorter job
    python benchmarks/bench_cell.py --no-profile

Driven in lockstep through the register contract (hmi.lockstep), exactly as the tests do;
the exactness check (every box at its pulse coordinate, encoder within PA10) runs as well, so
the figure is for the exact model, not a shortcut.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time

from cellspec.loader import load_cell
from emulator.cell import Cell
from hmi.linkage import link
from hmi.lockstep import LockstepDriver
from hmi.plan import plan_job


def run(boxes: int | None) -> dict[str, float]:
    desc = load_cell()
    job = plan_job(desc, boxes=boxes)
    cell = Cell(desc)
    drv = LockstepDriver(cell)
    t0 = time.perf_counter()
    drv.home()
    home_s = cell.now_ns / 1e9
    f_max, f_min = desc.motion.f_max_hz, desc.motion.f_min_hz

    def go(target: tuple[int, int, int, int]) -> None:
        lm = link(drv.positions(), target, f_max_hz=f_max, f_min_hz=f_min)
        freqs = tuple(lm.freq_hz(a) for a in "xyzw")
        drv.move(target, freqs, expected_s=lm.duration_s)  # type: ignore[arg-type]

    go(job.boxes[0].point("P").joints.as_tuple())
    worst = 0.0
    for box in job.boxes:
        for seg in box.segments:
            go(seg.move.target_pls)
            if seg.action == "grip":
                drv.grip()
            elif seg.action == "release":
                drv.release()
                for i, a in enumerate("xyzw"):
                    err = abs(cell.encoder_in_command_pulses(a) - seg.move.target_pls[i])
                    worst = max(worst, err)
    wall = time.perf_counter() - t0
    sim = cell.now_ns / 1e9
    return {
        "boxes": len(cell.placements),
        "homing_sim_s": home_s,
        "sim_s": sim,
        "wall_s": wall,
        "ratio": sim / wall,
        "scans_per_s": cell.scans / wall,
        "worst_encoder_error_pls": worst,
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
