"""Kinematics benchmark: the paper's closed form, vectorized, against a general solver.

    python benchmarks/bench_kinematics.py [--quick] [--points N] [--solver-sample M]

1. N random reachable points (default 1,000,000): distance → pulses → distance, vectorized,
   with the reachability checks on; prints seconds and the worst round-trip error.
2. On M of them (default 200), the same pulses → distance solution found by a general
   numerical solver: scipy.optimize.least_squares on the distance → pulses equations (eqs.
   2-9), started from the pallet centre; prints seconds per point, worst error, and the ratio.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import least_squares

from cellspec.loader import load_cell
from hmi.kinematics import Kinematics


def reachable_points(kin: Kinematics, n: int, seed: int) -> tuple[np.ndarray, ...]:
    """Uniform in joint space within every axis's travel, mapped to distance coordinates."""
    rng = np.random.default_rng(seed)
    ax = kin.axes
    xp = rng.uniform(ax.x.travel_min_mm, ax.x.travel_max_mm, n) * kin.x_div
    yp = np.radians(rng.uniform(ax.y.travel_min_deg, ax.y.travel_max_deg, n)) * kin.y_div
    zp = np.radians(rng.uniform(ax.z.travel_min_deg, ax.z.travel_max_deg, n)) * kin.z_div
    return kin.pulses_to_distance(xp, yp, zp)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="100,000 points, 50 solver points")
    ap.add_argument("--points", type=int, default=None)
    ap.add_argument("--solver-sample", type=int, default=None)
    ap.add_argument("--repeat", type=int, default=5, help="best of this many timed runs")
    args = ap.parse_args()
    n = args.points or (100_000 if args.quick else 1_000_000)
    m = args.solver_sample or (50 if args.quick else 200)
    kin = Kinematics.from_cell(load_cell())
    x, y, z = reachable_points(kin, n, seed=2015)

    best = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        pulses = kin.distance_to_pulses(x, y, z)
        back = kin.pulses_to_distance(*pulses)
        best = min(best, time.perf_counter() - t0)
    err = max(float(np.max(np.abs(b - a))) for a, b in zip((x, y, z), back, strict=True))
    per_point_closed = best / n
    print(f"closed form: {n:,} round trips (distance → pulses → distance, checked) "
          f"in {best:.3f} s ({per_point_closed * 1e9:.0f} ns/point); "
          f"worst round-trip error {err:.2e} mm")  # fmt: skip

    # General solver: find (x, y, z) with distance_to_pulses(x, y, z) = target pulses.
    scale = np.array([kin.x_div, kin.y_div, kin.z_div])
    x0 = np.array([1260.0, 0.0, -250.0])
    errs, t_solver = [], 0.0
    for i in range(m):
        target = np.array([float(pulses[0][i]), float(pulses[1][i]), float(pulses[2][i])])

        def residual(p: np.ndarray, target: np.ndarray = target) -> np.ndarray:
            q = kin.distance_to_pulses(p[0], p[1], p[2], check=False)
            return (np.array([float(v) for v in q]) - target) / scale

        t0 = time.perf_counter()
        sol = least_squares(residual, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                            max_nfev=5000)  # fmt: skip
        t_solver += time.perf_counter() - t0
        errs.append(float(np.max(np.abs(sol.x - np.array([x[i], y[i], z[i]])))))
    per_point_solver = t_solver / m
    print(f"general solver (scipy least_squares, Levenberg-Marquardt, on eqs. 2-9): {m} points in "
          f"{t_solver:.3f} s ({per_point_solver * 1e6:.0f} µs/point); "
          f"worst error {max(errs):.2e} mm, median {float(np.median(errs)):.2e} mm, "
          f"{sum(e > 1e-6 for e in errs)} of {m} off by > 1e-6 mm")  # fmt: skip
    print(f"ratio: closed form is {per_point_solver / per_point_closed:,.0f}× faster per point "
          f"(target ≥ 1,000×); million-point target < 0.5 s: "
          f"{'met' if n < 1_000_000 or best < 0.5 else 'NOT met'}")  # fmt: skip


if __name__ == "__main__":
    main()
