"""The PLC's Modbus TCP face: MBAP framing, per-connection pipelining, requests served at END.

Each connection parses complete ADUs out of its byte stream (one ADU split over several TCP
segments, or several ADUs in one segment, both work) and appends them to one queue shared by
all connections. The core calls `ModbusServer.service_requests` at the END of every scan; it
applies the queued requests to device memory one at a time, in arrival order, and sends the
responses. Between ENDs nothing touches memory, so every read sees one whole scan.

MBAP (Modbus TCP implementation guide v1.0b): transaction id echoed; protocol id ≠ 0 →
the ADU is dropped without a reply; a length field outside 2-254 cannot be resynchronised
on a stream, so the connection is closed; an ADU left incomplete for `frame_timeout_s` (a
length that promises more than is sent) closes the connection. Unit id: see UnitIdPolicy.

Run standalone: `python -m protocols.modbus_server [--host H] [--port P] [--speed S|free]`.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import enum
import logging
import signal
import struct
from collections import deque
from collections.abc import Callable
from types import TracebackType

from protocols.modbus_pdu import exception_pdu, handle_pdu
from protocols.pacing import CellRuntime, CountingCore, Scannable, precise_event_loop

log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"  # loopback: no open network default
DEFAULT_PORT = 5020
# R: FX3U-485ADP-MB station 1-247 (docs/hardware.md#fx3u-modbus, M); 1 as the default
DEFAULT_STATION = 1
FRAME_TIMEOUT_S = 1.0  # R (ours): time allowed for the rest of a started ADU
MAX_CONNECTIONS = 64  # R (ours): the issue asks for at least 16 concurrent clients
MAX_PENDING_PER_CONNECTION = 64  # R (ours): beyond this, stop reading that socket until END
GATEWAY_TARGET_FAILED = 0x0B  # spec v1.1b3 exception 0B

_MBAP = struct.Struct(">HHHB")  # transaction id, protocol id, length, unit id
_MAX_LENGTH = 254  # unit id + PDU of at most 253 bytes (ADU ≤ 260)


class UnitIdPolicy(enum.Enum):
    """What to do with a unit id that is neither 0, 0xFF nor the configured station."""

    IGNORE = "ignore"  # no reply: a serial FX3U station stays silent when not addressed
    GATEWAY_EXCEPTION = "exception-0B"  # reply exception 0B (gateway target failed)


class _Connection(asyncio.Protocol):
    """One client's byte stream → complete ADUs on the server's queue."""

    def __init__(self, server: ModbusServer) -> None:
        self.server = server
        self.buffer = bytearray()
        self.transport: asyncio.Transport | None = None
        self.pending = 0
        self.paused = False
        self.timer: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        if len(self.server.connections) >= self.server.max_connections:
            log.warning("refusing a Modbus connection: %d open", len(self.server.connections))
            transport.close()
            return
        self.server.connections.add(self)

    def connection_lost(self, exc: Exception | None) -> None:
        self.server.connections.discard(self)
        if self.timer is not None:
            self.timer.cancel()
        self.transport = None

    def data_received(self, data: bytes) -> None:
        buf = self.buffer
        buf += data
        server = self.server
        consumed = 0
        while len(buf) - consumed >= 7:
            tid, pid, length, unit = _MBAP.unpack_from(buf, consumed)
            if not 2 <= length <= _MAX_LENGTH:
                log.warning("closing Modbus connection: MBAP length %d outside 2-254", length)
                self.close()
                return
            end = consumed + 6 + length
            if len(buf) < end:
                break  # rest of this ADU still on its way
            if pid == 0:
                server.enqueue(self, tid, unit, bytes(buf[consumed + 7 : end]))
            consumed = end
        if consumed:
            del buf[:consumed]
        if self.timer is not None and (consumed or not buf):
            self.timer.cancel()
            self.timer = None
        if buf and self.timer is None:
            loop = asyncio.get_running_loop()
            self.timer = loop.call_later(server.frame_timeout_s, self._frame_timed_out)
        if self.pending >= server.max_pending and self.transport is not None:
            self.transport.pause_reading()
            self.paused = True

    def _frame_timed_out(self) -> None:
        self.timer = None
        if self.buffer:
            timeout_s = self.server.frame_timeout_s
            log.warning("closing Modbus connection: ADU incomplete for %.2f s", timeout_s)
            self.close()

    def close(self) -> None:
        self.buffer.clear()
        if self.transport is not None:
            self.transport.close()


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
        frame_timeout_s: float = FRAME_TIMEOUT_S,
        max_connections: int = MAX_CONNECTIONS,
        max_pending: int = MAX_PENDING_PER_CONNECTION,
    ) -> None:
        if not 1 <= station <= 247:
            raise ValueError(f"Modbus station must be 1-247 (FX3U-485ADP-MB), got {station}")
        self.core = core
        self.host = host
        self.port = port
        self.accepted_units = frozenset((0x00, 0xFF, station))
        self.unit_policy = unit_policy
        self.frame_timeout_s = frame_timeout_s
        self.max_connections = max_connections
        self.max_pending = max_pending
        self.connections: set[_Connection] = set()
        self.requests_served = 0
        self._queue: deque[tuple[_Connection, int, int, bytes]] = deque()
        self._server: asyncio.Server | None = None

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port); the real port when constructed with port=0."""
        if self._server is None:
            raise RuntimeError("ModbusServer is not started (use `async with`)")
        host, port = self._server.sockets[0].getsockname()[:2]
        return str(host), int(port)

    async def __aenter__(self) -> ModbusServer:
        loop = asyncio.get_running_loop()
        self._server = await loop.create_server(
            lambda: _Connection(self), self.host, self.port, reuse_address=True
        )
        self.core.end_services.append(self.service_requests)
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
        if self._server is not None:
            self._server.close()
            for conn in list(self.connections):
                conn.close()
            await self._server.wait_closed()
            self._server = None
        self._queue.clear()

    @property
    def pending_requests(self) -> int:
        """Requests queued for the next END."""
        return len(self._queue)

    async def serve_forever(self) -> None:
        """Wait until cancelled (the listening socket is served by the event loop)."""
        await asyncio.Event().wait()

    def enqueue(self, conn: _Connection, tid: int, unit: int, pdu: bytes) -> None:
        """Queue one request (called by a connection); refused unit ids follow the policy."""
        if unit not in self.accepted_units and self.unit_policy is UnitIdPolicy.IGNORE:
            return
        conn.pending += 1
        self._queue.append((conn, tid, unit, pdu))

    def service_requests(self) -> None:
        """END service: apply every queued request in arrival order and send the replies."""
        queue = self._queue
        if not queue:
            return
        memory, running = self.core.memory, self.core.running
        accepted = self.accepted_units
        out: dict[_Connection, bytearray] = {}
        pack = _MBAP.pack
        while queue:
            conn, tid, unit, pdu = queue.popleft()
            conn.pending -= 1
            if unit in accepted:
                reply = handle_pdu(pdu, memory, running=running)
            else:
                reply = exception_pdu(pdu[0], GATEWAY_TARGET_FAILED)
            chunk = out.get(conn)
            if chunk is None:
                chunk = out[conn] = bytearray()
            chunk += pack(tid, 0, len(reply) + 1, unit)
            chunk += reply
            self.requests_served += 1
        for conn, chunk in out.items():
            transport = conn.transport
            if transport is None or transport.is_closing():
                continue
            transport.write(chunk)
            if conn.paused and conn.pending < self.max_pending:
                conn.paused = False
                transport.resume_reading()


async def serve(
    runtime: CellRuntime,
    *,
    host: str = DEFAULT_HOST,
    port: int = DEFAULT_PORT,
    station: int = DEFAULT_STATION,
    unit_policy: UnitIdPolicy = UnitIdPolicy.IGNORE,
    on_listening: Callable[[tuple[str, int]], None] | None = None,
) -> None:
    """Run the core and its Modbus TCP face until cancelled (Ctrl-C under asyncio.run).

    on_listening is called with the bound (host, port) once the socket listens (port=0
    picks a free port).
    """
    server = ModbusServer(
        runtime.core, host=host, port=port, station=station, unit_policy=unit_policy
    )
    async with server, asyncio.TaskGroup() as tasks:
        if on_listening is not None:
            on_listening(server.address)
        tasks.create_task(runtime.run(), name="cell-runtime")
        tasks.create_task(server.serve_forever(), name="modbus-server")


def _speed(text: str) -> float | None:
    return None if text == "free" else float(text)


def main(argv: list[str] | None = None) -> None:
    """Standalone server on a CountingCore (the cell plugs in through `serve`)."""
    parser = argparse.ArgumentParser(description="FX3U Modbus TCP server (counting core)")
    parser.add_argument("--host", default=DEFAULT_HOST)
    parser.add_argument("--port", type=int, default=DEFAULT_PORT)
    parser.add_argument("--station", type=int, default=DEFAULT_STATION)
    parser.add_argument("--speed", type=_speed, default=1.0, help="speed factor, or 'free'")
    parser.add_argument("--scan-ms", type=float, default=1.0)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO)
    core = CountingCore(scan_period_ns=round(args.scan_ms * 1e6))
    runtime = CellRuntime(core, speed=args.speed)

    async def run() -> None:
        task = asyncio.current_task()
        assert task is not None
        # SIGTERM (docker stop, kubernetes) shuts down like Ctrl-C: cancel, clean up, exit.
        asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, task.cancel)
        await serve(runtime, host=args.host, port=args.port, station=args.station)

    runner = asyncio.Runner(loop_factory=precise_event_loop)
    with runner, contextlib.suppress(KeyboardInterrupt, asyncio.CancelledError):
        runner.run(run())


if __name__ == "__main__":
    main()
