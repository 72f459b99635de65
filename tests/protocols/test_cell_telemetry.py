"""What the single-process cell publishes (protocols/cell_telemetry.py) matches the topic tree
of docs/services.md, and its payloads show the cell as the core has it (read in lockstep)."""

from __future__ import annotations

import re
from pathlib import Path

from emulator.drive.params import AL_ERROR_EXCESSIVE
from protocols.cell_telemetry import CellFaults, CellTelemetry, alarm_text
from tests.helpers.cell import homed_cell, make_cell

ROOT = Path(__file__).resolve().parents[2]


def documented_topics() -> set[str]:
    page = (ROOT / "docs/services.md").read_text(encoding="utf-8")
    section = page[page.index("## Topic tree") : page.index("### A broker outage")]
    return set(re.findall(r"^\| `([^`]+)` \|", section, flags=re.M))


def test_the_documented_tree_is_what_the_cell_publishes() -> None:
    sample = CellTelemetry(make_cell()).sample()
    axes = {t.replace("/x/", "/<a>/") for t in sample if "/x/" in t}
    plain = {t for t in sample if not re.search(r"/[xyzw]/", t)}
    published = axes | plain | {"service/<service>", "telemetry/<service>"}
    assert documented_topics() - {"fault/<path>", "reply/fault/<path>"} == published
    assert {t for t in sample if "/w/" in t} == {"axis/w/position", "drive/w/alarm",
                                                 "drive/w/encoder"}  # fmt: skip


def test_payloads_follow_the_cell() -> None:
    cell = homed_cell()
    tele = CellTelemetry(cell)
    s = tele.sample()
    assert s["plc/status"]["virtual_time_ns"] == cell.now_ns and s["plc/status"]["homed"]
    assert s["axis/x/position"]["command_pls"] == 0
    CellFaults(cell).estop(True)
    cell.step(3)
    s = tele.sample()
    assert s["plc/status"]["estop"] and "emergency stop" in s["plc/status"]["alarms"]
    assert s["drive/y/alarm"]["warning"] == "AL.E6" and s["drive/y/alarm"]["state"] == (
        "forced-stop"
    )
    assert alarm_text(AL_ERROR_EXCESSIVE) == "AL.52" and alarm_text(None) is None
