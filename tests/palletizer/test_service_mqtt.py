"""The cabinet's services on a real mosquitto, watched and commanded with mosquitto_sub and
mosquitto_pub (clients we did not write): every service publishes its own devices' topics
under one tree, and each fault is answered by the one service that hosts its device, once
(docs/services.md, "One edge per service").

Expected values come from the fault table's promises (docs/services.md), the register
contract (D30: bit 1 the y drive's alarm, bit 6 the emergency stop) and the MR-J4-A codes
(AL.10 undervoltage, AL.E6 forced stop).
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterator
from typing import Any

from tests.helpers.mosquitto import Broker, Message, Subscriber, broker, publish, subscriber
from tests.helpers.services import SEPARATE, field_services, running_plc

CELL = "cab"
PREFIX = f"palletizer/{CELL}"
SERVICES = ("plc", "drive-x", "drive-y", "drive-z", "drive-w", "mechanics")
Y_DRIVE_BIT, ESTOP_BIT = 1 << 1, 1 << 6


def _mqtt(b: Broker) -> tuple[str, ...]:
    return ("--mqtt", b.address, "--cell", CELL, "--allow-faults", "--telemetry-hz", "20")


@contextlib.contextmanager
def cabinet() -> Iterator[tuple[Broker, Subscriber]]:
    """mosquitto, a subscriber to the whole tree, then the plc and its five field services."""
    with (
        broker() as b,
        subscriber(b, f"{PREFIX}/#") as sub,
        running_plc("--speed", "5", *_mqtt(b)) as plc,
        field_services(plc.link, tuple((*s, *_mqtt(b)) for s in SEPARATE)),
    ):
        for s in SERVICES:
            sub.wait_for(on(f"service/{s}", lambda p: p["online"]), timeout_s=60)
        yield b, sub


def on(topic: str, check: Callable[[dict[str, Any]], bool]) -> Callable[[Message], bool]:
    return lambda m: m.topic == f"{PREFIX}/{topic}" and check(m.payload)


def command(b: Broker, sub: Subscriber, path: str, body: dict[str, Any]) -> list[Message]:
    """Publish one fault with an id; every answer to it (waiting a second for a second one)."""
    rid = f"t-{path}"
    publish(b, f"{PREFIX}/fault/{path}", json.dumps({**body, "id": rid}))
    mine = on(f"reply/fault/{path}", lambda p: p.get("id") == rid)
    sub.wait_for(mine, timeout_s=20)
    return [m for m in sub.collect(1.0) if mine(m)]


def test_each_service_publishes_its_own_devices_topics() -> None:
    with cabinet() as (_, sub):
        sub.wait_for(on("plc/status", lambda p: p["servo_ready"]), timeout_s=60)
        for topic in ("job/progress", "axis/x/position", "drive/y/alarm", "drive/y/encoder",
                      "switches", "robot/joints", "gripper"):  # fmt: skip
            payload = sub.wait_for(on(topic, lambda p: True)).payload
            assert isinstance(payload["virtual_time_ns"], int)
        for s in SERVICES:  # one counter topic per service
            sub.wait_for(on(f"telemetry/{s}", lambda p: p["connects"] == 1))
        # the drive's own telemetry shows it ready (servo on), as the plc saw RD
        sub.wait_for(on("drive/x/alarm", lambda p: p["rd"] and p["state"] == "servo-on"))


def test_a_fault_is_answered_once_by_the_service_that_hosts_its_device() -> None:
    with cabinet() as (b, sub):
        sub.wait_for(on("plc/status", lambda p: p["servo_ready"]), timeout_s=60)
        answers = command(b, sub, "drive/y/alarm", {"code": "AL.10"})
        assert len(answers) == 1 and answers[0].payload["ok"], answers
        sub.wait_for(on("drive/y/alarm", lambda p: p["alarm"] == "AL.10" and not p["rd"]))
        # the drive's ALM and RD reach the plc over the field link: its y drive alarm bit
        sub.wait_for(on("plc/status", lambda p: p["alarm_bits"] & Y_DRIVE_BIT))
        sub.wait_for(on("telemetry/drive-y", lambda p: p["faults_applied"] == 1))
        # the E-stop is the plc's: the drives see EM2 open over the link
        answers = command(b, sub, "estop", {"pressed": True})
        assert len(answers) == 1 and answers[0].payload["ok"], answers
        sub.wait_for(on("plc/status", lambda p: p["estop"] and p["alarm_bits"] & ESTOP_BIT))
        sub.wait_for(on("drive/w/alarm", lambda p: p["warning"] == "AL.E6"))
        # a switch is the mechanics'
        answers = command(b, sub, "switch/z_dog/stuck", {"level": True})
        assert len(answers) == 1 and answers[0].payload["ok"], answers
        sub.wait_for(on("switches", lambda p: p["z_dog"] is True))
        sub.wait_for(on("telemetry/mechanics", lambda p: p["faults_applied"] == 1))
        # a pulse line ends at its drive
        answers = command(b, sub, "pulse/x/lost", {"pulses": 10})
        assert len(answers) == 1 and answers[0].payload["ok"], answers
        sub.wait_for(on("telemetry/drive-x", lambda p: p["faults_applied"] == 1))
        # power: refused in the cabinet, with the reason
        answers = command(b, sub, "power", {"on": False})
        assert len(answers) == 1 and answers[0].payload["ok"] is False
        assert "docker compose stop" in answers[0].payload["error"]
        sub.wait_for(on("telemetry/plc", lambda p: p["faults_applied"] == 1))


def test_the_plc_with_every_device_in_process_publishes_the_whole_tree() -> None:
    with (
        broker() as b,
        subscriber(b, f"{PREFIX}/#") as sub,
        running_plc("--field", "all", "--speed", "5", *_mqtt(b)),
    ):
        sub.wait_for(on("service/plc", lambda p: p["online"]), timeout_s=60)
        sub.wait_for(on("plc/status", lambda p: p["servo_ready"]), timeout_s=60)
        sub.wait_for(on("gripper", lambda p: True))
        got = {m.topic.removeprefix(f"{PREFIX}/") for m in sub.collect(0.5)}
        # the same tree as the single-process emulator publishes
        drives = {f"{k}/{a}/{leaf}" for a in "xyzw" for k, leaf in
                  (("axis", "position"), ("drive", "alarm"), ("drive", "encoder"))}  # fmt: skip
        plain = {"plc/status", "job/progress", "switches", "robot/joints", "gripper"}
        assert got == drives | plain | {"service/plc", "telemetry/plc"}
        answers = command(b, sub, "drive/q/block", {})  # every device here: unknown ones too
        assert answers[0].payload["ok"] is False and "no axis 'q'" in answers[0].payload["error"]
