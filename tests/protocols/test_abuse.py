"""A short run of each abuse of benchmarks/bench_abuse.py against the installed `palletizer
emulator` on loopback: fuzzed frames, 64 then 256 silent connections, a client that never
reads, flooders (and 60 abandoned 256 KiB segments). Each stops by itself; the assertions are
on behaviour (no crash, no traceback, well-formed replies, the honest client served in every
phase, slots reclaimed, memory bounded), never on durations. The figures are the benchmark's."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_abuse.py"
MIB = 1024


PHASES = ("fuzz", "connections", "never-reader", "flood")


@pytest.fixture(scope="module")
def report() -> dict:  # type: ignore[type-arg]
    """One emulator, every abuse in turn (short), the honest client polling throughout."""
    only = [arg for phase in PHASES for arg in ("--only", phase)]
    done = subprocess.run(
        [sys.executable, str(BENCH), *only, "--json", "--frames", "4000", "--seconds", "1"],
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return json.loads(done.stdout)  # type: ignore[no-any-return]


def test_no_crash_no_traceback_clean_stop(report: dict) -> None:  # type: ignore[type-arg]
    assert report["tracebacks"] == 0 and report["server_alive_at_end"]
    assert report["exit_status"] == 0  # and it still stops cleanly on SIGTERM


@pytest.mark.parametrize("phase", PHASES)
def test_honest_client_served_and_memory_bounded(report: dict, phase: str) -> None:  # type: ignore[type-arg]
    result = report["phases"][phase]
    assert result["honest_requests"] > 0, "the honest client was not served during the abuse"
    growth_kib = result["rss_after_kib"] - report["rss_start_kib"]
    assert growth_kib < 32 * MIB, f"RSS grew by {growth_kib} KiB"  # main grew ~75 MiB/s


def test_fuzzed_frames_all_answered_well_formed(report: dict) -> None:  # type: ignore[type-arg]
    fuzz = report["phases"]["fuzz"]
    assert fuzz["frames"] == 4000 and fuzz["bad_replies"] == 0


def test_silent_peers_are_reclaimed_and_the_active_client_kept(report: dict) -> None:  # type: ignore[type-arg]
    assert report["slots_reclaimed"] >= 256 - 64 - 1  # 256 silent peers opened, cap 64
    assert report["phases"]["connections"]["honest_reconnects"] == 0


def test_never_reader_and_flooders_ran(report: dict) -> None:  # type: ignore[type-arg]
    assert report["phases"]["never-reader"]["request_bytes_sent"] > 0
    assert report["phases"]["flood"]["replies"] > 0
