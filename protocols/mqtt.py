"""MQTT edge: telemetry out, fault commands in, over aiomqtt; a broker outage costs only messages.

    palletizer/<cell>/service/<service>     retained birth {"online": true, ...}; the last
                                            will (and a clean stop) set {"online": false}
    palletizer/<cell>/<topic>               telemetry: the source's topics (docs/services.md),
                                            retained: a late subscriber gets the state at once
    palletizer/<cell>/telemetry/<service>   published / dropped / connects counters
    palletizer/<cell>/fault/<path>          fault commands in (protocols/faults.py), only
                                            those of the devices this service hosts
    palletizer/<cell>/reply/fault/<path>    their answers

Two named tasks under one TaskGroup: `mqtt-connection` connects, publishes the birth,
subscribes to the fault commands and serves them, and on any loss waits (backoff doubling
from `backoff_min_s` to `backoff_max_s`) and connects again; `mqtt-telemetry` wakes `rate_hz`
times per wall second and publishes each topic whose payload changed, and only if the cell
scanned since the last wake (never more than one message per topic per scan). While there is
no connection, messages are dropped and counted; nothing here ever waits on the cell or
makes the cell wait: the cell runs in its own task, whole scans between event-loop turns.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import json
import logging
from collections.abc import Collection
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import aiomqtt

from cellspec.errors import PalletizerError
from protocols import faults

log = logging.getLogger(__name__)

TOPIC_ROOT = "palletizer"
DEFAULT_RATE_HZ = 10.0
BACKOFF_MIN_S = 0.1  # R (ours): first retry after a lost broker
BACKOFF_MAX_S = 5.0
PUBLISH_TIMEOUT_S = 1.0  # a message not written by then is dropped (counted)
KEEPALIVE_S = 5  # the broker declares us gone (and publishes the will) after 1.5 × this


class TelemetrySource(Protocol):
    """What a service publishes: topic (under palletizer/<cell>/) → JSON-ready payload."""

    @property
    def scans(self) -> int:
        """Scans run so far: no new scan, no new message."""

    @property
    def virtual_time_ns(self) -> int: ...

    def sample(self) -> dict[str, dict[str, Any]]: ...


class LinkState(enum.Enum):
    CONNECTING = "connecting"
    CONNECTED = "connected"
    WAITING = "waiting"  # lost or refused: waiting out the backoff


@dataclass(slots=True)
class TelemetryStats:
    """Counters of the edge (published on telemetry/<service> and printed at exit)."""

    published: int = 0
    dropped: int = 0
    connects: int = 0
    faults_applied: int = 0
    faults_refused: int = 0


def parse_broker(text: str) -> tuple[str, int]:
    """HOST:PORT (port 1-65535; HOST alone means port 1883); ValueError with the rule."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = text, "1883"
    if not host or not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
        raise ValueError(f"broker {text!r}: expected HOST:PORT with a port 1-65535")
    return host, int(port_text)


class MqttEdge:
    """Telemetry and the fault channel of one service (see the module docstring)."""

    def __init__(
        self,
        *,
        host: str,
        port: int,
        cell: str,
        service: str,
        source: TelemetrySource,
        fault_target: faults.FaultTarget | None = None,
        allow_faults: bool = False,
        devices: Collection[str] = faults.DEVICES,
        rate_hz: float = DEFAULT_RATE_HZ,
        backoff_min_s: float = BACKOFF_MIN_S,
        backoff_max_s: float = BACKOFF_MAX_S,
    ) -> None:
        if not rate_hz > 0:
            raise ValueError(f"MqttEdge rate_hz must be > 0, got {rate_hz}")
        self.host, self.port = host, port
        self.prefix = f"{TOPIC_ROOT}/{cell}"
        self.service = service
        self.source = source
        self.fault_target = fault_target
        self.allow_faults = allow_faults and fault_target is not None
        self.devices = frozenset(devices)  # whose faults this edge takes (faults.owner)
        self.period_s = 1.0 / rate_hz
        self.backoff_min_s, self.backoff_max_s = backoff_min_s, backoff_max_s
        self.stats = TelemetryStats()
        self.state = LinkState.CONNECTING
        self._client: aiomqtt.Client | None = None
        self._last: dict[str, dict[str, Any]] = {}  # per topic, the last payload sent
        self._last_scans = -1
        self._tried = asyncio.Event()  # the first connection attempt is over (either way)

    @property
    def service_topic(self) -> str:
        return f"{self.prefix}/service/{self.service}"

    @property
    def stats_topic(self) -> str:
        """This edge's counters, under the tree (one per service: the cabinet has six)."""
        return f"telemetry/{self.service}"

    def _status(self, online: bool) -> bytes:
        return json.dumps(
            {"online": online, "service": self.service, "faults_allowed": self.allow_faults}
        ).encode()

    async def run(self) -> None:
        """Run until cancelled; then mark the service offline (retained) if connected."""
        async with asyncio.TaskGroup() as tg:
            tg.create_task(self._connection(), name="mqtt-connection")
            tg.create_task(self._telemetry(), name="mqtt-telemetry")

    # ---- connection and fault commands --------------------------------------------------
    async def _connection(self) -> None:
        backoff = self.backoff_min_s
        will = aiomqtt.Will(self.service_topic, self._status(False), qos=1, retain=True)
        while True:
            self.state = LinkState.CONNECTING
            try:
                client = aiomqtt.Client(
                    self.host, self.port, identifier=f"{self.prefix}/{self.service}",
                    will=will, keepalive=KEEPALIVE_S, timeout=PUBLISH_TIMEOUT_S,
                )  # fmt: skip
                async with client:
                    await client.publish(self.service_topic, self._status(True), 1, True)
                    for f in faults.topic_filters(self.devices):
                        await client.subscribe(f"{self.prefix}/fault/{f}", qos=1)
                    self._client, self.state = client, LinkState.CONNECTED
                    self._tried.set()
                    self.stats.connects += 1
                    self._last.clear()  # a new session: publish every topic afresh
                    backoff = self.backoff_min_s
                    log.info("MQTT connected to %s:%d", self.host, self.port)
                    try:
                        async for message in client.messages:
                            await self._on_command(client, message)
                            _raise_if_cancelling()
                    except asyncio.CancelledError:
                        with contextlib.suppress(aiomqtt.MqttError):
                            await client.publish(self.service_topic, self._status(False), 1, True)
                        raise
            except aiomqtt.MqttError as exc:
                self._tried.set()
                log.warning("MQTT %s:%d: %s; retry in %.1f s", self.host, self.port, exc, backoff)
            finally:
                self._client = None
            self.state = LinkState.WAITING
            await asyncio.sleep(backoff)
            backoff = min(2 * backoff, self.backoff_max_s)

    async def _on_command(self, client: aiomqtt.Client, message: aiomqtt.Message) -> None:
        topic = message.topic.value
        payload = message.payload if isinstance(message.payload, bytes) else b""
        path = faults.command_path(topic, self.prefix)
        try:
            cmd = faults.parse_command(path, payload)
            if faults.owner(cmd.kind, cmd.target) not in self.devices:
                return  # another service's device: that service answers
            if not self.allow_faults or self.fault_target is None:
                raise faults.FaultError(
                    f"fault/{path}: refused: faults are off (start the service with --allow-faults)"
                )
            done = faults.apply(self.fault_target, cmd)
        except PalletizerError as exc:  # refused, or the device said no: answer, go on
            self.stats.faults_refused += 1
            answer = faults.reply(path, payload, error=str(exc))
            log.warning("%s", exc)
        else:
            self.stats.faults_applied += 1
            answer = faults.reply(path, payload, done=done)
            log.info("fault/%s: %s", path, done)
        await client.publish(faults.reply_topic(self.prefix, path), answer, qos=1)

    # ---- telemetry ------------------------------------------------------------------------
    async def _telemetry(self) -> None:
        await self._tried.wait()  # nothing counts as dropped before the broker was tried
        loop = asyncio.get_running_loop()
        next_s = loop.time()
        while True:
            next_s += self.period_s
            await asyncio.sleep(max(0.0, next_s - loop.time()))
            if loop.time() - next_s > self.period_s:
                next_s = loop.time()  # fell behind (a long catch-up): no burst afterwards
            await self.publish_changes()
            _raise_if_cancelling()

    async def publish_changes(self) -> None:
        """One telemetry round: every topic whose payload changed (the virtual time aside),
        if the source scanned since the last round; the stats topic last."""
        scans = self.source.scans
        if scans == self._last_scans:
            return
        self._last_scans = scans
        for topic, payload in self.source.sample().items():
            await self._send_if_changed(topic, payload)
        stats = {"virtual_time_ns": self.source.virtual_time_ns, **asdict(self.stats)}
        await self._send_if_changed(self.stats_topic, stats, counted=False)

    async def _send_if_changed(
        self, topic: str, payload: dict[str, Any], *, counted: bool = True
    ) -> None:
        last = self._last.get(topic)
        if last is not None and _same_apart_from_time(last, payload):
            return
        _raise_if_cancelling()  # stopping: the connection may be gone, that is no outage
        client = self._client
        if client is None:
            if counted:
                self.stats.dropped += 1
            return
        try:
            data = json.dumps(payload).encode()
            await client.publish(f"{self.prefix}/{topic}", data, qos=0, retain=True)
        except aiomqtt.MqttError:
            if counted:
                self.stats.dropped += 1
            return
        self._last[topic] = payload
        if counted:
            self.stats.published += 1


def _raise_if_cancelling() -> None:
    """Python 3.11's asyncio.wait_for (inside aiomqtt's publish) can swallow a cancel that
    races its inner future (CPython gh-86296, fixed in 3.12); Task.cancelling() still counts
    it, so re-raise it here, or a stop request would be lost."""
    task = asyncio.current_task()
    if task is not None and task.cancelling():
        raise asyncio.CancelledError


# Keys that change without news: a payload that differs only in these is not sent again.
# (`published` is news: the counter topic follows it, at most once per telemetry tick.)
VOLATILE_KEYS = frozenset({"virtual_time_ns", "scans"})


def _same_apart_from_time(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return len(a) == len(b) and all(k in VOLATILE_KEYS or b.get(k, a) == v for k, v in a.items())
