"""Field services as real subprocesses (`python -m palletizer.cli drive ...`) for the field
link tests and benchmarks: started against a master's address, stopped (or killed) by pid."""

from __future__ import annotations

import contextlib
import hashlib
import json
import signal
import subprocess
import sys
from collections.abc import Iterator
from typing import Any

from hmi.lockstep import LockstepDriver

from cellspec.description import CellDescription
from hmi.linkage import link
from hmi.plan import plan_job

SEPARATE = (
    ("drive", "--axis", "x"),
    ("drive", "--axis", "y"),
    ("drive", "--axis", "z"),
    ("drive", "--axis", "w"),
    ("mechanics",),
)
ONE_STATION = (("mechanics", "--drives", "x,y,z,w"),)
STOP_TIMEOUT_S = 10.0


def start_service(args: tuple[str, ...], link: str) -> subprocess.Popen[str]:
    """One field service joining the master at `link`."""
    return subprocess.Popen(
        [sys.executable, "-m", "palletizer.cli", *args, "--link", link, "--log-level", "warning"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def stop(proc: subprocess.Popen[str]) -> tuple[int, str, str]:
    """SIGTERM, then wait; (exit status, stdout, stderr). Killed if it does not stop."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        out, err = proc.communicate(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, out, err


@contextlib.contextmanager
def field_services(
    link: str, topology: tuple[tuple[str, ...], ...] = SEPARATE
) -> Iterator[list[subprocess.Popen[str]]]:
    """The field services of `topology`, running while the block runs."""
    procs = [start_service(args, link) for args in topology]
    try:
        yield procs
    finally:
        for p in procs:
            stop(p)


def play_job(cell: Any, desc: CellDescription, boxes: int) -> str:
    """Home, then palletize `boxes` through the register contract in lockstep (as
    benchmarks/fingerprint.py does); the SHA-256 of the complete snapshot afterwards."""
    drv = LockstepDriver(cell)
    drv.home()
    job = plan_job(desc, boxes=boxes)
    f_max, f_min = desc.motion.f_max_hz, desc.motion.f_min_hz

    def go(target: tuple[int, int, int, int]) -> None:
        lm = link(drv.positions(), target, f_max_hz=f_max, f_min_hz=f_min)
        freqs = tuple(lm.freq_hz(a) for a in "xyzw")
        drv.move(target, freqs, expected_s=lm.duration_s)  # type: ignore[arg-type]

    go(job.boxes[0].point("P").joints.as_tuple())
    for box in job.boxes:
        for seg in box.segments:
            go(seg.move.target_pls)
            if seg.action == "grip":
                drv.grip()
            elif seg.action == "release":
                drv.release()
    blob = json.dumps(cell.snapshot(), sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()
