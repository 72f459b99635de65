"""`palletizer demo` as a real subprocess: cell and HMI in one process over loopback Modbus."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

pytestmark = pytest.mark.e2e  # subprocesses on loopback (tests/conftest.py)

PALLETIZER = shutil.which("palletizer")
SUMMARY_FIELDS = {
    "boxes_planned", "boxes_placed", "boxes_put_down", "homing_s", "job_s", "cycle_s_per_box",
    "wall_s", "sim_per_wall", "largest_error_pls", "largest_place_error_pls",
    "largest_arrival_spread_ms", "scan_period_ms", "inp_window_pls", "speed", "modbus_requests",
}  # fmt: skip
AXES = {"x", "y", "z", "w"}
TEXT_LABELS = [
    "boxes placed",
    "homing",
    "job",
    "wall time",
    "largest error when a move was reported done (encoder vs target, command pulses)",
    "largest error at each box's release (encoder vs the box's place, command pulses)",
    "largest spread of the axes' arrival times within one linked move",
    "Modbus requests served",
]


def demo(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    assert PALLETIZER is not None, "the `palletizer` script is not installed"
    return subprocess.run(
        [PALLETIZER, "demo", *args], capture_output=True, text=True, timeout=timeout_s, check=False
    )


def test_demo_json_prints_one_object_with_the_summary() -> None:
    done = demo("--boxes", "2", "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)  # the whole of stdout is one JSON value
    assert isinstance(summary, dict) and set(summary) == SUMMARY_FIELDS
    assert summary["boxes_planned"] == 2
    assert summary["boxes_placed"] == 2  # the PLC's D500, read over Modbus
    assert summary["boxes_put_down"] == 2  # what the cell saw released
    assert summary["speed"] == "max" and summary["scan_period_ms"] == 1.0
    assert summary["homing_s"] > 0 and summary["job_s"] > 0
    assert summary["cycle_s_per_box"] == pytest.approx(summary["job_s"] / 2, abs=1e-3)
    assert set(summary["largest_error_pls"]) == AXES
    assert set(summary["largest_place_error_pls"]) == AXES
    # ten moves per box, each at least a write of targets, of frequencies, of M11, and a poll
    assert summary["modbus_requests"] >= 2 * 10 * 4
    assert "boxes" not in done.stderr  # no progress bar in JSON mode


def test_demo_text_prints_the_summary_lines() -> None:
    done = demo("--boxes", "1")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert [ln.split(":")[0] for ln in lines] == TEXT_LABELS
    assert lines[0].split()[2:5] == ["1", "of", "1"]
    # the in-position window is named with its parameter and value (PA10's default, 100)
    assert "in-position window PA10 = 100 pulses" in lines[4]
    assert "the cell saw 1 put down" in lines[0]
    assert "speed max" in lines[3]
    assert "1/1 boxes" in done.stderr  # the progress bar, one line per box when not a tty


@pytest.mark.parametrize(
    ("args", "flag"),
    [
        (("--speed", "0"), "--speed"),
        (("--speed", "abc"), "--speed"),
        (("--speed", "-3"), "--speed"),
        (("--boxes", "0"), "--boxes"),
    ],
)
def test_demo_bad_flags_exit_2_naming_the_flag(args: tuple[str, ...], flag: str) -> None:
    done = demo(*args)
    assert done.returncode == 2
    assert f"argument {flag}" in done.stderr
    assert args[1] in done.stderr
    assert done.stdout == ""


def test_demo_more_boxes_than_the_pallet_holds_exits_2() -> None:
    done = demo("--boxes", "28")  # 3 × 3 × 3 = 27 (cell.toml)
    assert done.returncode == 2
    assert "28" in done.stderr and "1..27" in done.stderr
    assert "Traceback" not in done.stderr
