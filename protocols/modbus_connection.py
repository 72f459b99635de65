"""One Modbus TCP connection as an asyncio protocol around the pure MBAP decoder: its request
queue (capped while parsing), its flow control (pause_writing/resume_writing: a client that does
not take its replies is neither served nor read) and its close reasons. The server that owns it
(`modbus_server.ModbusServer`) decides admission, queues and END service."""

from __future__ import annotations

import asyncio
import contextlib
import enum
import logging
import socket
import time
from collections import deque
from dataclasses import dataclass
from typing import Protocol

from protocols.mbap import Frame, MbapDecoder

log = logging.getLogger("protocols.modbus_server")

KEEPALIVE_IDLE_S = 60  # R (ours): TCP keep-alive probes after 60 s of silence,
KEEPALIVE_INTERVAL_S = 10  # every 10 s,
KEEPALIVE_COUNT = 3  # 3 unanswered probes close the connection (~90 s for a vanished peer)


class ConnectionOwner(Protocol):
    """What a connection needs of its server."""

    max_pending: int
    frame_timeout_s: float

    def admit(self, conn: Connection, host: str) -> None: ...

    def forget(self, conn: Connection, reason: CloseReason) -> None: ...

    def enqueue(self, conn: Connection, frames: list[Frame]) -> None: ...

    def requeue(self, conn: Connection) -> None: ...


class CloseReason(enum.Enum):
    """Why a connection was closed (logged with each close)."""

    PEER = "closed by the client"
    LOST = "connection lost (reset, or keep-alive probes unanswered)"
    FRAMING = "MBAP framing error"
    INCOMPLETE = "ADU left incomplete"
    IDLE = "idle timeout"
    RECLAIMED = "slot reclaimed for a new client (connection cap, idle longest)"
    NOT_ALLOWED = "peer not in --allow-from"
    SHUTDOWN = "server shutting down"


@dataclass(slots=True)
class ServerStats:
    """What the server did, for tests, benchmarks and logs."""

    accepted: int = 0
    requests_served: int = 0
    requests_dropped: int = 0  # queued by connections that closed before END
    closes: dict[CloseReason, int] | None = None
    ends_cut_by_budget: int = 0  # ENDs that left work for the next scan
    max_end_ns: int = 0  # longest END service, wall time (includes time the OS ran others)
    max_end_cpu_ns: int = 0  # longest END service, this thread's CPU time

    def count_close(self, reason: CloseReason) -> None:
        if self.closes is None:
            self.closes = {}
        self.closes[reason] = self.closes.get(reason, 0) + 1

    def closed(self, reason: CloseReason) -> int:
        return (self.closes or {}).get(reason, 0)


class Connection(asyncio.Protocol):
    """One client: its decoder, its request queue, its flow-control state."""

    def __init__(self, server: ConnectionOwner) -> None:
        self.server = server
        self.decoder = MbapDecoder()
        self.queue: deque[tuple[int, int, bytes]] = deque()  # (transaction id, unit id, PDU)
        self.out = bytearray()  # replies of the current END
        self.flushing = False  # in the current END's list of connections to send to
        self.transport: asyncio.Transport | None = None
        self.peer = "?"
        self.reading = True
        self.write_paused = False
        self.queued = False  # in the server's fresh or backlog ring
        self.last_active_ns = time.monotonic_ns()
        self.timer: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        peer = transport.get_extra_info("peername")
        self.peer = f"{peer[0]}:{peer[1]}" if peer else "?"
        self.server.admit(self, str(peer[0]) if peer else "")

    def connection_lost(self, exc: Exception | None) -> None:
        if self.transport is not None:  # not closed by us: by the client, or lost
            self.server.forget(self, CloseReason.LOST if exc else CloseReason.PEER)
        self.transport = None

    def data_received(self, data: bytes) -> None:
        self.last_active_ns = time.monotonic_ns()
        self.pull(data)

    def pull(self, data: bytes = b"") -> None:
        """Queue frames from `data` and the decoder's buffer up to the cap; pause or resume."""
        server = self.server
        frames = self.decoder.feed(data, limit=server.max_pending - len(self.queue))
        if not isinstance(frames, list) or self.decoder.error is not None:
            error = self.decoder.error
            log.warning("Modbus %s: %s", self.peer, error.reason if error else "framing error")
            self.close(CloseReason.FRAMING)
            return
        if frames:
            server.enqueue(self, frames)
            if self.timer is not None:
                self.timer.cancel()
                self.timer = None
        transport = self.transport
        if transport is None:
            return
        want = not self.write_paused and not self.decoder.has_frame
        want = want and len(self.queue) < server.max_pending
        if want != self.reading:
            self.reading = want
            (transport.resume_reading if want else transport.pause_reading)()
        if want and self.decoder.buffered and self.timer is None:
            loop = asyncio.get_running_loop()
            self.timer = loop.call_later(server.frame_timeout_s, self._frame_timed_out)
        elif not want and self.timer is not None:
            self.timer.cancel()
            self.timer = None

    def pause_writing(self) -> None:
        self.write_paused = True  # the client is not taking its replies: stop serving it
        self.pull()

    def resume_writing(self) -> None:
        self.write_paused = False
        self.last_active_ns = time.monotonic_ns()
        self.server.requeue(self)
        self.pull()

    def _frame_timed_out(self) -> None:
        self.timer = None
        if self.decoder.buffered and not self.decoder.has_frame:
            self.close(CloseReason.INCOMPLETE)

    def close(self, reason: CloseReason) -> None:
        """Close with a logged reason; queued work is dropped."""
        if self.transport is not None:
            self.server.forget(self, reason)
            self.transport.close()
            self.transport = None


def set_keepalive(sock: socket.socket) -> None:
    """TCP keep-alive on an accepted socket (Linux option names; others keep the OS defaults)."""
    with contextlib.suppress(OSError):
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)
        for name, value in (
            ("TCP_KEEPIDLE", KEEPALIVE_IDLE_S),
            ("TCP_KEEPINTVL", KEEPALIVE_INTERVAL_S),
            ("TCP_KEEPCNT", KEEPALIVE_COUNT),
        ):
            option = getattr(socket, name, None)
            if option is not None:
                sock.setsockopt(socket.IPPROTO_TCP, option, value)
