"""`palletizer hmi run --home --json`, the compose demo's command: it homes, runs the job and
prints one JSON object as its last line, with the keys `palletizer demo --json` shares."""

from __future__ import annotations

import json

from tests.helpers.e2e import hmi, running_emulator


def test_hmi_run_home_json_prints_one_summary_line() -> None:
    with running_emulator() as emu:
        done = hmi(emu.port, "run", "--boxes", "1", "--home", "--json", timeout_s=120)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert len(lines) == 1  # no progress bar in JSON mode
    summary = json.loads(lines[-1])
    assert summary["boxes_planned"] == 1 and summary["boxes_placed"] == 1
    assert summary["moves"] > 0 and summary["wall_s"] >= summary["job_wall_s"] > 0
