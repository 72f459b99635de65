"""Home offset per axis per scan period: where each joint stands after `cmd_home`, from its Z
phase (joint 0), in command pulses.

    python benchmarks/homing_offset.py               # scans 0.5, 1, 5, 10 ms, QUICK start
    python benchmarks/homing_offset.py --scans-us 1000 2000

The cell is the default one with [plc] scan_period_us set and the axes started as the tests'
QUICK start (x just in front of its rear limit, y, z, w just past their DOGs). After st_homed
it runs 200 ms more (the loops settle) and prints, per axis, the encoder in command pulses
(`Cell.encoder_in_command_pulses`), whether the axis's DOG is ON, and the simulated homing time.
A zero signal taken as an interrupt (docs/hardware.md#positioning-instructions) gives the same
figures at every scan period.
"""

from __future__ import annotations

import argparse
import json

from cellspec.loader import loads_cell
from emulator.cell import Cell
from protocols import contract

AXES = ("x", "y", "z", "w")
QUICK = {"x_mm": 1000.0, "y_deg": 10.0, "z_deg": 6.5, "w_deg": 6.0}
SETTLE_NS = 200_000_000


def homed_cell(scan_us: int) -> tuple[Cell, float]:
    """A default cell at `scan_us`, homed from QUICK; returns it and the homing time, s."""
    text = f"[plc]\nscan_period_us = {scan_us}\n[start]\n"
    text += "".join(f"{k} = {v!r}\n" for k, v in QUICK.items())
    cell = Cell(loads_cell(text, file="<homing_offset>", over_defaults=True))
    m = cell.memory.m
    cmd, homed = contract.BY_NAME["cmd_home"].ref.index, contract.BY_NAME["st_homed"].ref.index
    m[cmd] = 1
    cell.run_until(condition=lambda c: not m[cmd] and bool(m[homed]), time_ns=60_000_000_000)
    if not m[homed]:
        raise SystemExit(f"scan {scan_us} us: not homed after 60 s")
    t = cell.now_ns / 1e9
    cell.run_until(time_ns=cell.now_ns + SETTLE_NS)
    return cell, t


def offsets(scan_us: int) -> dict[str, object]:
    cell, t = homed_cell(scan_us)
    sw = cell.robot.switches()
    return {
        "scan_ms": scan_us / 1000,
        "homing_s": round(t, 4),
        "offset_pls": {a: round(cell.encoder_in_command_pulses(a), 3) for a in AXES},
        "on_dog": {a: sw[a].dog for a in AXES},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--scans-us", type=int, nargs="+", default=[500, 1000, 5000, 10000])
    args = ap.parse_args()
    for scan_us in args.scans_us:
        print(json.dumps(offsets(scan_us)))


if __name__ == "__main__":
    main()
