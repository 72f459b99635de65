"""The PLC's Modbus TCP face: connections, bounded per-connection queues, service at END of scan.

Each connection feeds its bytes to a pure `MbapDecoder` (protocols/mbap.py) and queues at most
`max_pending` requests; the decoder keeps the rest of the stream and the socket stops being
read until END makes room, so the cap holds while parsing. The core calls
`ModbusServer.service_requests` at the END of every scan; it serves the connections round
robin (those that had nothing queued first, one request each; then the backlogged ones, up to
BACKLOG_QUANTUM each per turn), applying each request to device memory, and stops when it has
used its budget (`end_budget_ns`, by default 20 % of the scan period in wall time, sending the
replies included; at least one request per END). Between ENDs nothing touches memory, so
every read sees one whole scan.

Resources are bounded per connection (protocols/modbus_connection.py): replies wait in the
transport only up to `output_high_water` bytes; past it (`pause_writing`) the connection is
neither served nor read until its client takes its replies. Work queued by a connection that
closes is dropped. At the connection cap a new client is admitted by closing the connection
idle longest (the Modbus TCP implementation guide's advice on connection management); TCP
keep-alive finds vanished peers; an optional idle timeout closes silent ones. Every close is
logged with its reason.

MBAP (guide v1.0b): transaction id echoed; protocol id ≠ 0 → dropped without a reply; a length
field outside 2-254 closes the connection; an ADU left incomplete for `frame_timeout_s` closes
it. Unit id: see UnitIdPolicy. Who may connect and write: `protocols.modbus_access`.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import functools
import logging
import time
from collections import deque
from collections.abc import Callable
from types import TracebackType
from typing import Any

from protocols.mbap import Frame, encode
from protocols.modbus_access import OPEN, AccessPolicy
from protocols.modbus_connection import CloseReason, Connection, ServerStats, set_keepalive
from protocols.modbus_diag import Diagnostics
from protocols.modbus_pdu import exception_pdu, handle_pdu
from protocols.pacing import CellRuntime, Scannable

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "DEFAULT_STATION",
    "END_BUDGET_FRACTION",
    "MAX_CONNECTIONS",
    "CloseReason",
    "ModbusServer",
    "ServerStats",
    "UnitIdPolicy",
    "serve",
]

log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"  # loopback: no open network default
DEFAULT_PORT = 5020
# R: FX3U-485ADP-MB station 1-247 (docs/hardware.md#fx3u-modbus, M); 1 as the default
DEFAULT_STATION = 1
FRAME_TIMEOUT_S = 1.0  # R (ours): time allowed for the rest of a started ADU
MAX_CONNECTIONS = 64  # R (ours)
MAX_PENDING_PER_CONNECTION = 64  # R (ours): requests queued per connection; the rest wait unread
OUTPUT_HIGH_WATER = 64 * 1024  # R (ours): reply bytes buffered per connection before it pauses
END_BUDGET_FRACTION = 0.2  # R (ours): END service may use 20 % of the scan period (wall time)
BACKLOG_QUANTUM = 8  # R (ours): requests per turn for a backlogged connection (fresh ones: 1)
SEND_NS_ESTIMATE = 10_000  # first estimate of sending one connection's replies (then measured)
GATEWAY_TARGET_FAILED = 0x0B  # spec v1.1b3 exception 0B


class UnitIdPolicy(enum.Enum):
    """What to do with a unit id that is neither 0, 0xFF nor the configured station."""

    IGNORE = "ignore"  # no reply: a serial FX3U station stays silent when not addressed
    GATEWAY_EXCEPTION = "exception-0B"  # reply exception 0B (gateway target failed)


class ModbusServer:
    """Modbus TCP server for a core's device memory; `async with` starts and stops it."""

    def __init__(
        self,
        core: Scannable,
        *,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        station: int = DEFAULT_STATION,
        unit_policy: UnitIdPolicy = UnitIdPolicy.IGNORE,
        access: AccessPolicy = OPEN,
        frame_timeout_s: float = FRAME_TIMEOUT_S,
        idle_timeout_s: float | None = None,
        max_connections: int = MAX_CONNECTIONS,
        max_pending: int = MAX_PENDING_PER_CONNECTION,
        output_high_water: int = OUTPUT_HIGH_WATER,
        end_budget_ns: int | None = None,
    ) -> None:
        if not 1 <= station <= 247:
            raise ValueError(f"Modbus station must be 1-247 (FX3U-485ADP-MB), got {station}")
        if max_connections < 1 or max_pending < 1:
            raise ValueError("max_connections and max_pending must be ≥ 1")
        self.core = core
        self.host = host
        self.port = port
        self.accepted_units = frozenset((0x00, 0xFF, station))
        self.unit_policy = unit_policy
        self.access = access
        self.frame_timeout_s = frame_timeout_s
        self.idle_timeout_s = idle_timeout_s
        self.max_connections = max_connections
        self.max_pending = max_pending
        self.output_high_water = output_high_water
        if end_budget_ns is None:
            end_budget_ns = round(core.scan_period_ns * END_BUDGET_FRACTION)
        self.end_budget_ns = end_budget_ns
        self.connections: set[Connection] = set()
        self.stats = ServerStats()
        self.diagnostics = Diagnostics()  # one "port": FC08/0B/0C counters, listen-only mode
        self._fresh: deque[Connection] = deque()  # had nothing queued: served first
        self._backlog: deque[Connection] = deque()  # still have work after their turn
        self._pending = 0
        self._send_ns_per_connection = SEND_NS_ESTIMATE
        self._server: asyncio.Server | None = None
        self._sweeper: asyncio.TimerHandle | None = None

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port); the real port when constructed with port=0."""
        if self._server is None:
            raise RuntimeError("ModbusServer is not started (use `async with`)")
        host, port = self._server.sockets[0].getsockname()[:2]
        return str(host), int(port)

    @property
    def requests_served(self) -> int:
        return self.stats.requests_served

    @property
    def pending_requests(self) -> int:
        """Requests queued for the coming ENDs (over all connections)."""
        return self._pending

    async def __aenter__(self) -> ModbusServer:
        loop = asyncio.get_running_loop()
        self._server = await loop.create_server(
            lambda: Connection(self), self.host, self.port, reuse_address=True
        )
        self.core.end_services.append(self.service_requests)
        if self.idle_timeout_s is not None:
            self._sweeper = loop.call_later(self._sweep_period_s, self._sweep)
        log.info("Modbus TCP server on %s:%d", *self.address)
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        with contextlib.suppress(ValueError):
            self.core.end_services.remove(self.service_requests)
        if self._sweeper is not None:
            self._sweeper.cancel()
        if self._server is not None:
            self._server.close()
            for conn in list(self.connections):
                conn.close(CloseReason.SHUTDOWN)
            await self._server.wait_closed()
            self._server = None

    async def serve_forever(self) -> None:
        """Wait until cancelled (the listening socket is served by the event loop)."""
        await asyncio.Event().wait()

    # ---- connections ----

    def admit(self, conn: Connection, host: str) -> None:
        """Admit an accepted connection (access policy, connection cap: close the idlest)."""
        transport = conn.transport
        assert transport is not None
        if not self.access.admits(host):
            self.stats.count_close(CloseReason.NOT_ALLOWED)
            log.warning("Modbus %s refused: %s", conn.peer, CloseReason.NOT_ALLOWED.value)
            conn.transport = None
            transport.close()
            return
        if len(self.connections) >= self.max_connections:
            idlest = min(self.connections, key=lambda c: c.last_active_ns)
            idlest.close(CloseReason.RECLAIMED)
        self.connections.add(conn)
        self.stats.accepted += 1
        transport.set_write_buffer_limits(high=self.output_high_water)
        sock = transport.get_extra_info("socket")
        if sock is not None:
            set_keepalive(sock)

    def forget(self, conn: Connection, reason: CloseReason) -> None:
        """Drop a closing connection and its queued work; log the reason."""
        self.connections.discard(conn)
        self.stats.count_close(reason)
        if reason is CloseReason.FRAMING:
            self.diagnostics.saw_framing_error()
        self.stats.requests_dropped += len(conn.queue)
        self._pending -= len(conn.queue)
        conn.queue.clear()
        if conn.timer is not None:
            conn.timer.cancel()
            conn.timer = None
        level = (
            logging.INFO if reason in (CloseReason.PEER, CloseReason.SHUTDOWN) else logging.WARNING
        )
        log.log(level, "Modbus %s closed: %s", conn.peer, reason.value)

    @property
    def _sweep_period_s(self) -> float:
        assert self.idle_timeout_s is not None
        return min(1.0, self.idle_timeout_s / 4)

    def _sweep(self) -> None:
        assert self.idle_timeout_s is not None
        oldest_ns = time.monotonic_ns() - round(self.idle_timeout_s * 1e9)
        for conn in [c for c in self.connections if c.last_active_ns < oldest_ns]:
            conn.close(CloseReason.IDLE)
        self._sweeper = asyncio.get_running_loop().call_later(self._sweep_period_s, self._sweep)

    # ---- requests ----

    def enqueue(self, conn: Connection, frames: list[Frame]) -> None:
        """Queue a connection's frames (protocol id ≠ 0 and, by policy, other units dropped)."""
        accepted = self.accepted_units
        ignore = self.unit_policy is UnitIdPolicy.IGNORE
        before = len(conn.queue)
        diag = self.diagnostics
        for f in frames:
            if f.protocol_id == 0:
                diag.saw_bus_message()
            if f.protocol_id != 0 or (ignore and f.unit_id not in accepted):
                continue  # guide 3.1.3: not Modbus; a station not addressed stays silent
            conn.queue.append((f.transaction_id, f.unit_id, f.pdu))
        self._pending += len(conn.queue) - before
        if before == 0:
            self.requeue(conn)

    def requeue(self, conn: Connection) -> None:
        """Put a connection with queued work in line for the next END."""
        if conn.queue and not conn.queued and not conn.write_paused:
            conn.queued = True
            self._fresh.append(conn)

    def service_requests(self) -> None:
        """END service: serve queued requests round robin within the budget, send replies.

        The budget covers the whole service: requests, closes (logged) and sending the replies,
        whose cost per connection is estimated from the previous ENDs."""
        fresh, backlog = self._fresh, self._backlog
        if not fresh and not backlog:
            return
        clock = time.perf_counter_ns
        start_cpu_ns = time.thread_time_ns()
        start_ns = clock()
        deadline_ns = start_ns + self.end_budget_ns
        memory, running, access = self.core.memory, self.core.running, self.access
        diag = self.diagnostics
        run = functools.partial(
            handle_pdu, memory=memory, running=running, access=access, diag=diag
        )
        accepted = self.accepted_units
        touched: list[Connection] = []
        send_ns = self._send_ns_per_connection
        served = 0
        worked = False  # a request served or a connection closed
        while (fresh or backlog) and not (
            worked and clock() + len(touched) * send_ns >= deadline_ns
        ):
            turn = 1 if fresh else BACKLOG_QUANTUM
            conn = fresh.popleft() if fresh else backlog.popleft()
            conn.queued = False
            if conn.transport is not None and conn.transport.is_closing():
                conn.close(CloseReason.LOST)  # a write failed (peer gone): drop its work now
                worked = True
            if conn.transport is None or conn.write_paused or not conn.queue:
                continue  # closed (work dropped), or parked until resume_writing
            if not conn.flushing:
                conn.flushing = True
                touched.append(conn)
            queue, out = conn.queue, conn.out
            for _ in range(min(turn, len(queue))):
                tid, unit, pdu = queue.popleft()
                if unit in accepted:
                    reply = diag.serve(pdu, unit, run)  # None: listen-only, no reply
                else:
                    reply = exception_pdu(pdu[0] if pdu else 0, GATEWAY_TARGET_FAILED)
                if reply is not None:
                    out += encode(tid, unit, reply)
                served += 1
                worked = True
                if clock() + len(touched) * send_ns >= deadline_ns:
                    break
            if queue:
                conn.queued = True
                backlog.append(conn)
        self._pending -= served
        self.stats.requests_served += served
        if fresh or backlog:
            self.stats.ends_cut_by_budget += 1
        send_start_ns = clock()
        now_ns = time.monotonic_ns()
        for conn in touched:
            transport = conn.transport
            conn.flushing = False
            if transport is not None and conn.out:
                conn.last_active_ns = now_ns
                transport.write(conn.out)  # may call pause_writing
            conn.out.clear()
            if conn.transport is not None and 2 * len(conn.queue) <= self.max_pending:
                conn.pull()  # half the queue free: take buffered frames, resume reading
        end_ns = clock()
        if touched:  # running mean over about 8 ENDs
            measured = (end_ns - send_start_ns) // len(touched)
            self._send_ns_per_connection += (measured - send_ns) // 8
        stats = self.stats
        stats.max_end_ns = max(stats.max_end_ns, end_ns - start_ns)
        stats.max_end_cpu_ns = max(stats.max_end_cpu_ns, time.thread_time_ns() - start_cpu_ns)


async def serve(
    runtime: CellRuntime,
    *,
    on_listening: Callable[[tuple[str, int]], None] | None = None,
    on_stopped: Callable[[ServerStats], None] | None = None,
    **server_options: Any,
) -> None:
    """Run the core and its Modbus TCP face until cancelled (Ctrl-C under asyncio.run).

    `server_options` are ModbusServer's keyword arguments (host, port, station, access,
    idle_timeout_s, ...). Paced, the END budget is 20 % of the scan's wall time (scan period /
    speed). on_listening is called with the bound (host, port) once the socket listens,
    on_stopped with the server's statistics when it has stopped.
    """
    if runtime.speed is not None and "end_budget_ns" not in server_options:
        wall_scan_ns = runtime.core.scan_period_ns / runtime.speed
        server_options["end_budget_ns"] = round(wall_scan_ns * END_BUDGET_FRACTION)
    server = ModbusServer(runtime.core, **server_options)
    try:
        async with server, asyncio.TaskGroup() as tasks:
            if on_listening is not None:
                on_listening(server.address)
            tasks.create_task(runtime.run(), name="cell-runtime")
            tasks.create_task(server.serve_forever(), name="modbus-server")
    finally:
        if on_stopped is not None:
            on_stopped(server.stats)
