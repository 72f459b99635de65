"""`palletizer demo --program plc-kinematics`: the PLC-side kinematics program over real
loopback Modbus TCP, one box."""

from __future__ import annotations

import json

import pytest

from palletizer.cli import build_parser
from palletizer.demo import demo_main


def test_the_option_parses() -> None:
    args = build_parser().parse_args(["demo", "--program", "plc-kinematics", "--boxes", "1"])
    assert args.program == "plc-kinematics"
    with pytest.raises(SystemExit):
        build_parser().parse_args(["demo", "--program", "nope"])


def test_demo_places_a_box_with_the_plc_kinematics_program(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert demo_main(boxes=1, speed=None, as_json=True, program="plc-kinematics") == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["boxes_placed"] == summary["boxes_put_down"] == 1
    assert max(summary["largest_place_error_pls"].values()) < 5  # at the planned Q
