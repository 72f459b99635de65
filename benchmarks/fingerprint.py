"""Fingerprint of the cell's behaviour: the SHA-256 of the complete snapshot after a short job.

    python benchmarks/fingerprint.py            # 2-box job, prints the hash and the figures
    python benchmarks/fingerprint.py --boxes 27 # the whole job (about 10 s)
    python benchmarks/fingerprint.py --drop cpu.scan_state.positioning_idle

A refactor that keeps behaviour bit for bit prints the same line before and after
(`state_sha256` leaves the program's text out, so a comment edit in the .il keeps it). `--drop`
(repeatable, a dotted path into the snapshot) hashes the snapshot without that entry, to
compare with a version whose snapshot did not have it yet.
"""

from __future__ import annotations

import argparse
import hashlib
import json

from lockstep_job import run_lockstep_job

from cellspec.loader import load_cell
from emulator.cell import Cell


def fingerprint(boxes: int, drop: tuple[str, ...] = ()) -> dict[str, object]:
    cell = Cell(load_cell())
    worst = run_lockstep_job(cell, boxes).worst_release_error_pls
    snap = cell.snapshot()
    for path in drop:
        *parents, leaf = path.split(".")
        node = snap
        for key in parents:
            node = node[key]
        del node[leaf]
    blob = json.dumps(snap, sort_keys=True).encode()
    # The snapshot carries the program's text: a comment edit in the .il changes the complete
    # hash. The state hash leaves the text out, so it shows behaviour alone.
    program = snap["cpu"]["program"]
    snap["cpu"]["program"] = {k: v for k, v in program.items() if k not in ("text", "file")}
    state = json.dumps(snap, sort_keys=True).encode()
    return {
        "boxes": len(cell.placements),
        "sim_s": cell.now_ns / 1e9,
        "worst_release_error_pls": round(worst, 6),
        "snapshot_sha256": hashlib.sha256(blob).hexdigest(),
        "state_sha256": hashlib.sha256(state).hexdigest(),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--boxes", type=int, default=2)
    ap.add_argument("--drop", action="append", default=[], metavar="PATH")
    args = ap.parse_args()
    print(json.dumps(fingerprint(args.boxes, tuple(args.drop))))


if __name__ == "__main__":
    main()
