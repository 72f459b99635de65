"""The compose demo on a real Docker engine: scripts/docker-demo builds the images (FROM the
local Debian base, the package from a wheel folder), runs `docker-compose up`, waits for the
demo service, and takes it all down. A mosquitto_sub on the host watches the telemetry of the
plc container through the published broker port.

Minutes long and root-only (it starts dockerd): marked `docker`, and run only when asked:
    PALLETIZER_DOCKER=1 python -m pytest -m docker
"""

from __future__ import annotations

import json
import os
import subprocess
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


def test_compose_demo_places_every_box_and_telemetry_reaches_the_host(tmp_path: Path) -> None:
    telemetry = tmp_path / "telemetry.txt"
    env = {**os.environ, "KEEP_TELEMETRY": str(telemetry)}
    done = subprocess.run(
        [str(ROOT / "scripts/docker-demo")], capture_output=True, text=True, env=env,
        timeout=3600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["boxes_planned"] == BOXES and summary["boxes_placed"] == BOXES
    seen: dict[str, list[dict[str, object]]] = {}
    for line in telemetry.read_text().splitlines():
        topic, _, payload = line.partition(" ")
        seen.setdefault(topic, []).append(json.loads(payload))
    assert {"online": True, "service": "emulator", "faults_allowed": True} in seen[
        "palletizer/cell1/service/emulator"
    ]
    progress = seen["palletizer/cell1/job/progress"]
    assert max(int(p["boxes_placed"]) for p in progress) == BOXES  # type: ignore[call-overload]
    assert any(p["homed"] for p in seen["palletizer/cell1/plc/status"])
