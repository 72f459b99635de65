"""A real mosquitto broker for the tests, on a free loopback port, and mosquitto_sub/_pub
(clients we did not write) to watch and command through it.

`broker()` starts `mosquitto -c` with a one-listener config (127.0.0.1 only, no persistence)
and waits until it accepts connections; `Broker.stop()` / `start()` take it down and bring
it back on the same port (a broker outage). `Subscriber` runs `mosquitto_sub -v -F` and parses
each line into (retained, topic, JSON payload).
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import shutil
import socket
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

START_TIMEOUT_S = 10.0  # hang guards only


def need(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        pytest.fail(f"{tool} is not installed (apt-get install mosquitto mosquitto-clients)")
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Broker:
    port: int
    conf: Path
    proc: subprocess.Popen[bytes] | None = None

    @property
    def address(self) -> str:
        return f"127.0.0.1:{self.port}"

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [need("mosquitto"), "-c", str(self.conf)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            with (
                contextlib.suppress(OSError),
                socket.create_connection(("127.0.0.1", self.port), timeout=0.2),
            ):
                return
            time.sleep(0.02)
        self.stop()
        pytest.fail(f"mosquitto did not listen on {self.address}")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=10)
        self.proc = None


@contextlib.contextmanager
def broker() -> Iterator[Broker]:
    with tempfile.TemporaryDirectory() as tmp:
        port = free_port()
        conf = Path(tmp) / "mosquitto.conf"
        conf.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\npersistence false\n")
        b = Broker(port, conf)
        b.start()
        try:
            yield b
        finally:
            b.stop()


@dataclass(frozen=True)
class Message:
    retained: bool
    topic: str
    payload: Any  # parsed JSON


@dataclass
class Subscriber:
    """`mosquitto_sub -v` on a topic filter; messages() returns what arrived so far."""

    proc: subprocess.Popen[bytes]
    received: list[Message] = field(default_factory=list)
    _partial: bytes = b""

    def _drain(self, timeout_s: float) -> None:
        """Read what the pipe holds (raw: a buffered reader would hide lines from select)."""
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        ready, _, _ = select.select([fd], [], [], timeout_s)
        if not ready:
            return
        data = os.read(fd, 1 << 16)
        *lines, self._partial = (self._partial + data).split(b"\n")
        for line in lines:
            retained, topic, payload = line.decode().split(" ", 2)
            self.received.append(Message(retained == "1", topic, json.loads(payload)))

    def wait_for(
        self, match: Callable[[Message], bool], timeout_s: float = 10.0, *, after: int = 0
    ) -> Message:
        """The first message that matches, among those received from number `after` on
        (already here or arriving within timeout_s)."""
        seen = after
        deadline = time.monotonic() + timeout_s
        while True:
            for m in self.received[seen:]:
                if match(m):
                    return m
            seen = len(self.received)
            left = deadline - time.monotonic()
            if left <= 0:
                topics = sorted({m.topic for m in self.received})
                pytest.fail(f"no matching message within {timeout_s} s; topics seen: {topics}")
            self._drain(min(left, 0.2))

    def collect(self, seconds: float) -> list[Message]:
        """Everything that arrives within `seconds` (wall), appended to received."""
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self._drain(left)
        return self.received


@contextlib.contextmanager
def subscriber(b: Broker, topic: str) -> Iterator[Subscriber]:
    proc = subprocess.Popen(
        [need("mosquitto_sub"), "-h", "127.0.0.1", "-p", str(b.port), "-t", topic,
         "-q", "1", "-F", "%r %t %p"],
        stdout=subprocess.PIPE, bufsize=0,
    )  # fmt: skip
    try:
        yield Subscriber(proc)
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def publish(b: Broker, topic: str, payload: str) -> None:
    """One message with mosquitto_pub (QoS 1)."""
    subprocess.run(
        [need("mosquitto_pub"), "-h", "127.0.0.1", "-p", str(b.port), "-t", topic,
         "-q", "1", "-m", payload],
        check=True, timeout=10,
    )  # fmt: skip
