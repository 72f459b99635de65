"""The MQTT edge (protocols/mqtt.py) on the real cell, against a real mosquitto, watched and
commanded with mosquitto_sub / mosquitto_pub: the topic tree, every fault of the table applied
and answered and visible as the signals show it, refusals, and never more than one message
per topic per scan.

Expected values come from the fault table's own promises (docs/services.md) and the register
contract (D30 bit 6 emergency stop), the MR-J4-A alarm codes (AL.10, AL.20, AL.52).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import pytest

from emulator.cell import Cell
from protocols.cell_telemetry import CellFaults, CellTelemetry
from protocols.mqtt import MqttEdge
from protocols.pacing import CellRuntime, precise_event_loop
from tests.helpers.cell import homed_cell, set_move
from tests.helpers.mosquitto import Broker, Message, Subscriber, broker, publish, subscriber

T = TypeVar("T")
PREFIX = "palletizer/t1"
ESTOP_BIT = 1 << 6


class EdgeThread:
    """The cell paced at `speed` and its MQTT edge, on a background event loop."""

    def __init__(self, cell: Cell, b: Broker, *, speed: float | None, allow: bool,
                 rate_hz: float = 20.0) -> None:  # fmt: skip
        self.cell = cell
        self.edge = MqttEdge(
            host="127.0.0.1", port=b.port, cell="t1", service="emulator",
            source=CellTelemetry(cell), fault_target=CellFaults(cell), allow_faults=allow,
            rate_hz=rate_hz,
        )  # fmt: skip
        self.speed = speed
        self.loop: asyncio.AbstractEventLoop | None = None
        self._main: asyncio.Task[None] | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        with (
            asyncio.Runner(loop_factory=precise_event_loop) as r,
            contextlib.suppress(asyncio.CancelledError),
        ):
            r.run(self._go())

    async def _go(self) -> None:
        self.loop = asyncio.get_running_loop()
        self._main = asyncio.current_task()
        self._ready.set()
        async with asyncio.TaskGroup() as tg:
            tg.create_task(CellRuntime(self.cell, speed=self.speed).run(), name="cell")
            tg.create_task(self.edge.run(), name="mqtt")

    def call(self, fn: Callable[[], T]) -> T:
        """fn() on the loop, between scans."""
        assert self.loop is not None

        async def run() -> T:
            return fn()

        return asyncio.run_coroutine_threadsafe(run(), self.loop).result(10)

    def __enter__(self) -> EdgeThread:
        self._thread.start()
        assert self._ready.wait(10)
        return self

    def __exit__(self, *exc: object) -> None:
        assert self.loop is not None and self._main is not None
        self.loop.call_soon_threadsafe(self._main.cancel)
        self._thread.join(10)


@contextlib.contextmanager
def running(
    cell: Cell, *, speed: float | None = 1.0, allow: bool = True, rate_hz: float = 20.0
) -> Iterator[tuple[Broker, Subscriber, EdgeThread]]:
    with (
        broker() as b,
        subscriber(b, f"{PREFIX}/#") as sub,
        EdgeThread(cell, b, speed=speed, allow=allow, rate_hz=rate_hz) as et,
    ):
        sub.wait_for(lambda m: m.topic == f"{PREFIX}/plc/status")  # connected, subscribed
        yield b, sub, et


def command(b: Broker, sub: Subscriber, path: str, body: dict[str, Any]) -> dict[str, Any]:
    """Publish a fault command with mosquitto_pub; the answer mosquitto_sub saw."""
    rid = f"req-{path}-{len(sub.received)}"
    publish(b, f"{PREFIX}/fault/{path}", json.dumps({**body, "id": rid}))
    m = sub.wait_for(
        lambda m: m.topic == f"{PREFIX}/reply/fault/{path}" and m.payload.get("id") == rid
    )
    return dict(m.payload)


def on(topic: str, check: Callable[[dict[str, Any]], bool]) -> Callable[[Message], bool]:
    return lambda m: m.topic == f"{PREFIX}/{topic}" and check(m.payload)


def test_topic_tree_birth_units_and_virtual_time() -> None:
    with running(homed_cell()) as (b, sub, _):
        birth = sub.wait_for(lambda m: m.topic == f"{PREFIX}/service/emulator")
        assert birth.payload == {"online": True, "service": "emulator", "faults_allowed": True}
        with subscriber(b, f"{PREFIX}/service/#") as late:  # retained: a late client sees it
            assert late.wait_for(lambda m: True).retained
        want = {"plc/status", "job/progress", "switches", "robot/joints", "gripper",
                "telemetry/emulator"} | {
            f"{kind}/{a}/{leaf}" for a in "xyzw" for kind, leaf in
            (("axis", "position"), ("drive", "alarm"), ("drive", "encoder"))
        }  # fmt: skip
        for topic in sorted(want):
            m = sub.wait_for(lambda m, t=topic: m.topic == f"{PREFIX}/{t}")
            assert isinstance(m.payload["virtual_time_ns"], int)
        pos = sub.wait_for(on("axis/x/position", lambda p: True)).payload
        assert set(pos) == {"virtual_time_ns", "command_pls"}
        joints = sub.wait_for(on("robot/joints", lambda p: True)).payload
        assert set(joints) == {"virtual_time_ns", "x_mm", "y_deg", "z_deg", "w_deg"}
        assert "encoder_pls" in sub.wait_for(on("drive/y/encoder", lambda p: True)).payload
        status = sub.wait_for(on("plc/status", lambda p: True)).payload
        assert status["homed"] and status["alarm_bits"] == 0 and status["powered"]


def test_every_fault_is_answered_and_shows_on_the_signals() -> None:
    cell = homed_cell()
    with running(cell) as (b, sub, et):
        # drive block: a moving axis; the droop grows until AL.52
        et.call(lambda: set_move(cell, (200_000, 0, 0, 0), (50_000, 0, 0, 0)))
        sub.wait_for(on("axis/x/position", lambda p: p["command_pls"] > 5_000))
        assert command(b, sub, "drive/x/block", {"on": True})["ok"]
        sub.wait_for(on("drive/x/alarm", lambda p: p["alarm"] == "AL.52" and not p["rd"]))
        sub.wait_for(on("plc/status", lambda p: p["alarm_bits"] & 1 and not p["moving"]))
        assert command(b, sub, "drive/x/block", {"on": False})["ok"]
        # a drive alarm from outside
        ans = command(b, sub, "drive/z/alarm", {"code": "AL.10"})
        assert ans == {"fault": "drive/z/alarm", "ok": True, "done": "drive z in AL.10",
                       "id": ans["id"]}  # fmt: skip
        sub.wait_for(on("drive/z/alarm", lambda p: p["alarm"] == "AL.10"))
        sub.wait_for(on("plc/status", lambda p: p["alarm_bits"] & (1 << 2)))
        # encoder error
        assert command(b, sub, "encoder/y/error", {})["ok"]
        sub.wait_for(on("drive/y/alarm", lambda p: p["alarm"] == "AL.20"))
        # a stuck switch, then freed
        assert command(b, sub, "switch/z_dog/stuck", {"level": True})["ok"]
        sub.wait_for(on("switches", lambda p: p["z_dog"] is True))
        assert command(b, sub, "switch/z_dog/stuck", {"level": None})["ok"]
        sub.wait_for(on("switches", lambda p: p["z_dog"] is False))  # homing left z past it
        # pulses lost on the line: pending in the cell until pulses flow
        assert command(b, sub, "pulse/w/lost", {"pulses": 25})["ok"]
        assert et.call(lambda: dict(cell.line_faults.pending_pls)) == {"w": 25}
        # emergency stop
        assert command(b, sub, "estop", {"pressed": True})["ok"]
        sub.wait_for(on("plc/status", lambda p: p["estop"] and p["alarm_bits"] & ESTOP_BIT))
        sub.wait_for(on("drive/w/alarm", lambda p: p["warning"] == "AL.E6"))
        # power cut and restore: the homed flag is lost
        assert command(b, sub, "power", {"on": False})["ok"]
        sub.wait_for(on("plc/status", lambda p: not p["powered"]))
        assert command(b, sub, "power", {"on": True})["ok"]
        sub.wait_for(on("plc/status", lambda p: p["powered"] and not p["homed"]))
        stats = sub.wait_for(on("telemetry/emulator", lambda p: p["faults_applied"] == 10))
        assert stats.payload["faults_refused"] == 0


@pytest.mark.parametrize(
    ("path", "body", "error"),
    [
        ("drive/q/block", {}, "fault/drive/q/block: no axis 'q' (axes x, y, z, w)"),
        ("drive/x/alarm", {"code": "AL.XZ"}, "alarm code 'AL.XZ' must look like AL.10"),
        ("pulse/x/lost", {"pulses": 0}, '"pulses" 0 must be a whole number ≥ 1'),
        ("estop", {"pressed": True, "hard": 1}, "fault/estop: unknown key(s) hard"),
        ("laser/x", {}, "fault/laser/x: no such fault"),
    ],
)
def test_bad_commands_are_refused_with_the_reason(path: str, body: dict[str, Any],
                                                   error: str) -> None:  # fmt: skip
    with running(homed_cell()) as (b, sub, _):
        ans = command(b, sub, path, body)
        assert ans["ok"] is False and error in ans["error"]


def test_faults_are_refused_without_allow_faults_and_nothing_changes() -> None:
    cell = homed_cell()
    with running(cell, allow=False) as (b, sub, et):
        ans = command(b, sub, "estop", {"pressed": True})
        assert ans["ok"] is False and "faults are off" in ans["error"]
        assert "--allow-faults" in ans["error"]
        assert et.call(lambda: cell.estop_pressed) is False


def test_never_more_than_one_message_per_topic_per_scan() -> None:
    # 0.005x: one 1 ms scan per 0.2 wall s, while the edge wakes 100 times a second
    with running(make_moving_cell(), speed=0.005, rate_hz=100.0) as (_, sub, _et):
        got = sub.collect(1.5)
    by_topic: dict[str, list[int]] = {}
    for m in got:
        if "virtual_time_ns" in m.payload and not m.retained:
            by_topic.setdefault(m.topic, []).append(m.payload["virtual_time_ns"])
    assert by_topic[f"{PREFIX}/telemetry/emulator"]
    for topic, times in by_topic.items():
        assert len(times) == len(set(times)), f"{topic}: two messages in one scan: {times}"


def make_moving_cell() -> Cell:
    cell = homed_cell()
    set_move(cell, (200_000, 0, 0, 0), (50_000, 0, 0, 0))  # so positions change every scan
    return cell


def test_the_counter_topic_follows_what_the_edge_published() -> None:
    cell = homed_cell()
    with running(cell) as (_b, sub, et):
        et.call(lambda: set_move(cell, (40_000, 0, 0, 0), (20_000, 0, 0, 0)))
        sub.wait_for(on("axis/x/position", lambda p: p["command_pls"] == 40_000))
        seen = sub.wait_for(on("telemetry/emulator", lambda p: p["published"] > 20)).payload
        # the retained counter a newcomer reads is no older than one tick
        assert seen["published"] <= et.call(lambda: et.edge.stats.published)
