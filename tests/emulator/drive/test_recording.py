"""MR-J4-A against its frozen recording: every recorded input sequence replayed on the model as
it is now gives the recorded state after every step, exactly (floats bit for bit).

The recording (data/drive_recording.json, written by tests/helpers/drive_recording.py) was
made once from an earlier form of the model; it stands for the model's behaviour, so `advance`
needs no second copy of the rules to be compared with. Floats come from math.exp/math.log, so
exactness assumes the same libm as the machine that wrote it (Debian 12, as CI).
"""

from __future__ import annotations

import json
from typing import Any

import pytest

from tests.helpers.drive_recording import PATH, replay

SCENARIOS: list[dict[str, Any]] = json.loads(PATH.read_text())["scenarios"]


def test_the_recording_covers_what_it_claims() -> None:
    rows = [row for s in SCENARIOS for row in s["rows"] if row[0] != "error"]
    forms = {s["params"]["pa13"] & 0xFF for s in SCENARIOS}
    assert forms == {0x00, 0x01, 0x02, 0x10, 0x11, 0x12}  # every form, both logics
    states = {row[7] for row in rows}
    assert states == {"off", "ready", "servo-on", "forced-stop", "alarm"}
    assert {row[8] for row in rows} == {None, 0x35, 0x52}  # AL.35, AL.52
    assert {row[9] for row in rows} == {None, 0x99, 0xE6}  # stroke end, forced stop
    ops = {op[0] for s in SCENARIOS for op in s["ops"]}
    assert ops == {"a", "i", "off", "on", "reset", "block", "place", "param", "save", "load"}
    assert any(row[10] >> 3 & 1 for row in rows)  # OP seen
    assert any(row[12] for row in rows)  # command pulses lost with RD off (before RD, alarm)


@pytest.mark.parametrize("scenario", SCENARIOS, ids=[s["name"] for s in SCENARIOS])
def test_replay_equals_the_recording(scenario: dict[str, Any]) -> None:
    got = replay(scenario["params"], scenario["ops"])
    want = scenario["rows"]
    assert len(got) == len(want)
    for k, (g, w) in enumerate(zip(got, want, strict=True)):
        assert g == w, f"step {k} {scenario['ops'][k]}: got {g}, recorded {w}"
