"""The compose demo on a real Docker engine: scripts/docker-demo builds the images (FROM the
local Debian base, the package from a wheel folder), runs `docker-compose up` (the cabinet:
plc, four drives, mechanics, each its own container), waits for the demo service, then stops
drive-y in the middle of a second job (tests/docker/dead_drive.py: the dead-drive alarm, and
recovery after `start drive-y`), and takes it all down. A mosquitto_sub on the host watches
the telemetry of all six cell services through the published broker port.

Minutes long and root-only (it starts dockerd): marked `docker`, and run only when asked:
    PALLETIZER_DOCKER=1 python -m pytest -m docker
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BOXES = 27  # the default pallet pattern

pytestmark = [
    pytest.mark.docker,
    pytest.mark.skipif(
        os.environ.get("PALLETIZER_DOCKER") != "1", reason="set PALLETIZER_DOCKER=1 to run"
    ),
]


SERVICES = ("plc", "drive-x", "drive-y", "drive-z", "drive-w", "mechanics")
TOPIC = "palletizer/cell1/"
Y_DRIVE_ALARM_BIT = 1 << 1  # D30 (docs/register-map.md)


def test_compose_cabinet_places_every_box_survives_a_dead_drive_and_telemetry_reaches_the_host(
    tmp_path: Path,
) -> None:
    telemetry = tmp_path / "telemetry.txt"
    env = {**os.environ, "KEEP_TELEMETRY": str(telemetry),
           "AFTER_DEMO": f"{sys.executable} -m tests.docker.dead_drive"}  # fmt: skip
    done = subprocess.run(
        [str(ROOT / "scripts/docker-demo")], capture_output=True, text=True, env=env,
        timeout=3600, check=False, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["boxes_planned"] == BOXES and summary["boxes_placed"] == BOXES
    result = [ln for ln in done.stderr.splitlines() if ln.startswith("dead-drive: result ")]
    dead = json.loads(result[-1].removeprefix("dead-drive: result "))
    print(f"compose demo: {json.dumps(summary)}\ndead drive: {json.dumps(dead)}")  # with -s
    assert dead["alarm_code"] & Y_DRIVE_ALARM_BIT
    assert (dead["y_inp"], dead["y_alm"], dead["rd"]) == (False, False, False)
    assert dead["job_exit"] != 0 and dead["homed"] and dead["alarm_code_after"] == 0
    seen: dict[str, list[dict[str, object]]] = {}
    for line in telemetry.read_text().splitlines():
        topic, _, payload = line.partition(" ")
        seen.setdefault(topic.removeprefix(TOPIC), []).append(json.loads(payload))
    for service in SERVICES:
        assert {"online": True, "service": service, "faults_allowed": True} in seen[
            f"service/{service}"
        ]
    # drive-y stopped cleanly (offline), then came back
    assert [p["online"] for p in seen["service/drive-y"]][-2:] == [False, True]
    progress = seen["job/progress"]
    assert max(int(p["boxes_placed"]) for p in progress) == BOXES  # type: ignore[call-overload]
    assert any(p["homed"] for p in seen["plc/status"])
    assert any(int(p["alarm_bits"]) & Y_DRIVE_ALARM_BIT for p in seen["plc/status"])  # type: ignore[call-overload]
    assert seen["gripper"] and seen["drive/y/encoder"] and seen["robot/joints"]
