"""Fingerprint of the cell's behaviour: the SHA-256 of the complete snapshot after a short job.

    python benchmarks/fingerprint.py            # 2-box job, prints the hash and the figures
    python benchmarks/fingerprint.py --boxes 27 # the whole job (about 10 s)
    python benchmarks/fingerprint.py --drop cpu.scan_state.positioning_idle

A refactor that keeps behaviour bit for bit prints the same line before and after. `--drop`
(repeatable, a dotted path into the snapshot) hashes the snapshot without that entry, to
compare with a version whose snapshot did not have it yet.
"""

from __future__ import annotations

import argparse
import hashlib
import json

from cellspec.loader import load_cell
from emulator.cell import Cell
from hmi.linkage import link
from hmi.lockstep import LockstepDriver
from hmi.plan import plan_job


def fingerprint(boxes: int, drop: tuple[str, ...] = ()) -> dict[str, object]:
    desc = load_cell()
    job = plan_job(desc, boxes=boxes)
    cell = Cell(desc)
    drv = LockstepDriver(cell)
    drv.home()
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
    snap = cell.snapshot()
    for path in drop:
        *parents, leaf = path.split(".")
        node = snap
        for key in parents:
            node = node[key]
        del node[leaf]
    blob = json.dumps(snap, sort_keys=True).encode()
    return {
        "boxes": len(cell.placements),
        "sim_s": cell.now_ns / 1e9,
        "worst_release_error_pls": round(worst, 6),
        "snapshot_sha256": hashlib.sha256(blob).hexdigest(),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--boxes", type=int, default=2)
    ap.add_argument("--drop", action="append", default=[], metavar="PATH")
    args = ap.parse_args()
    print(json.dumps(fingerprint(args.boxes, tuple(args.drop))))


if __name__ == "__main__":
    main()
