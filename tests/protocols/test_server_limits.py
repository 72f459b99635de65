"""Resources under abuse, on real loopback sockets with the core stepped by the test (lockstep):
a client that never reads, a segment of thousands of requests, work of closed connections,
round-robin service within the END budget, slot reclaim, idle timeout, keep-alive.

Waiting loops only wait for loopback I/O (bounded, they fail rather than hang); nothing asserts
a duration."""

from __future__ import annotations

import asyncio
import socket
import struct

from protocols.mbap import encode
from protocols.modbus_server import CloseReason, ModbusServer
from protocols.pacing import CountingCore
from tests.protocols.test_server import adu, read_adu, until

READ_125 = bytes.fromhex("03 0000 007D")  # FC03, 125 registers: a 257-byte reply ADU


def raw_client(address: tuple[str, int], *, rcvbuf: int | None = None) -> socket.socket:
    """A non-blocking loopback socket (a small receive buffer makes a slow reader)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    if rcvbuf is not None:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    sock.connect(address)
    sock.setblocking(False)
    return sock


def send_some(sock: socket.socket, data: bytes) -> int:
    """Bytes of `data` the kernel took without blocking."""
    try:
        return sock.send(data)
    except BlockingIOError:
        return 0


async def drain_replies(sock: socket.socket, count: int, core: CountingCore) -> list[int]:
    """Read `count` reply ADUs (stepping the core while waiting); their transaction ids."""
    data = bytearray()
    tids: list[int] = []
    for _ in range(20000):
        try:
            chunk = sock.recv(65536)
            if not chunk:
                raise AssertionError("server closed the connection")
            data += chunk
        except BlockingIOError:
            core.step(1)
            await asyncio.sleep(0.0005)
        while len(data) >= 7:
            tid, _, length = struct.unpack_from(">HHH", data)
            if len(data) < 6 + length:
                break
            tids.append(tid)
            del data[: 6 + length]
        if len(tids) >= count:
            return tids
    raise AssertionError(f"only {len(tids)} of {count} replies")


def the_connection(server: ModbusServer) -> object:
    (conn,) = server.connections
    return conn


async def test_a_client_that_never_reads_is_paused_with_bounded_buffers() -> None:
    core = CountingCore()
    server = ModbusServer(core, port=0, max_pending=8, output_high_water=4096, end_budget_ns=10**9)
    async with server:
        slow = raw_client(server.address, rcvbuf=4096)
        await until(lambda: len(server.connections) == 1)
        (conn,) = server.connections
        stream = b"".join(encode(i & 0xFFFF, 1, READ_125) for i in range(20000))
        sent = 0
        for _ in range(3000):  # flood without reading, scanning all the while
            sent += send_some(slow, stream[sent:])
            core.step(1)
            await asyncio.sleep(0)
            if conn.write_paused and not conn.reading and send_some(slow, stream[sent:]) == 0:
                break
        assert conn.write_paused and not conn.reading
        transport = conn.transport
        assert transport is not None
        # replies buffered ≤ high water + one END's replies; requests ≤ the cap; input ≤ one read
        assert transport.get_write_buffer_size() <= 4096 + 8 * 257
        assert len(conn.queue) <= 8
        assert conn.decoder.buffered <= 256 * 1024 + 260
        # an honest client is served at the next END meanwhile
        reader, writer = await asyncio.open_connection(*server.address)
        writer.write(adu(1, "08 0000 ABCD"))
        await until(lambda: server.pending_requests > len(conn.queue))
        core.step(1)
        assert await read_adu(reader) == adu(1, "08 0000 ABCD")
        # once the slow client reads, it gets every reply it asked for, in order
        answered = sent // len(encode(0, 1, READ_125))
        tids = await drain_replies(slow, answered, core)
        assert tids[:answered] == [i & 0xFFFF for i in range(answered)]
        slow.close()
        writer.close()


async def test_the_pending_cap_holds_while_parsing_one_huge_segment() -> None:
    core = CountingCore()
    async with ModbusServer(core, port=0, max_pending=64, end_budget_ns=10**9) as server:
        sock = raw_client(server.address)
        stream = b"".join(
            encode(i, 1, bytes.fromhex("08 0000") + i.to_bytes(2)) for i in range(4000)
        )
        sock.setblocking(True)
        sock.sendall(stream)  # 48,000 bytes in one call
        sock.setblocking(False)
        await until(lambda: server.pending_requests == 64)
        (conn,) = server.connections
        await until(lambda: not conn.reading)
        assert server.pending_requests == 64  # not 4000: the rest waits in the decoder, unread
        core.step(1)
        assert server.requests_served == 64
        assert await drain_replies(sock, 4000, core) == list(range(4000))
        sock.close()


async def test_work_of_a_closed_connection_is_dropped() -> None:
    core = CountingCore()
    async with ModbusServer(core, port=0) as server:
        _, writer = await asyncio.open_connection(*server.address)
        writer.write(b"".join(adu(i, f"06 012C {i + 1:04X}") for i in range(10)))  # D300 := ...
        await until(lambda: server.pending_requests == 10)
        writer.close()
        await until(lambda: not server.connections)
        core.step(1)
        assert core.memory.get_word("D", 300) == 0
        assert server.pending_requests == 0
        assert server.stats.requests_dropped == 10 and server.requests_served == 0


async def test_round_robin_one_request_each_turn_within_the_budget() -> None:
    core = CountingCore()
    async with ModbusServer(core, port=0, end_budget_ns=0) as server:  # budget 0: one per END
        clients = [await asyncio.open_connection(*server.address) for _ in range(3)]
        for n, (_, writer) in enumerate(clients):
            writer.write(b"".join(adu(16 * n + i, f"08 0000 {16 * n + i:04X}") for i in range(3)))
            await until(lambda n=n: server.pending_requests == 3 * (n + 1))  # type: ignore[misc]
        order = []
        for _ in range(9):
            core.step(1)
            for reader, _ in clients:
                try:
                    answer = await asyncio.wait_for(read_adu(reader), 0.05)
                except TimeoutError:
                    continue
                order.append(struct.unpack(">H", answer[:2])[0])
        assert order == [0, 16, 32, 1, 17, 33, 2, 18, 34]
        assert server.stats.ends_cut_by_budget == 8
        for _, writer in clients:
            writer.close()


async def test_a_fresh_client_is_served_before_a_backlog() -> None:
    core = CountingCore()
    async with ModbusServer(core, port=0, end_budget_ns=0) as server:
        _, flood_w = await asyncio.open_connection(*server.address)
        flood_w.write(b"".join(adu(i, "03 0000 0001") for i in range(64)))
        await until(lambda: server.pending_requests == 64)
        core.step(1)  # the flooder's first request; 63 left in its backlog
        reader, writer = await asyncio.open_connection(*server.address)
        writer.write(adu(0x7777, "08 0000 7777"))
        await until(lambda: server.pending_requests == 64)
        core.step(1)
        assert await read_adu(reader) == adu(0x7777, "08 0000 7777")
        flood_w.close()
        writer.close()


async def test_silent_peers_never_lock_a_new_client_out() -> None:
    core = CountingCore()
    async with ModbusServer(core, port=0, max_connections=4) as server:
        silent = [raw_client(server.address) for _ in range(4)]  # "vanished": never send
        await until(lambda: len(server.connections) == 4)
        honest = []
        for k in range(6):
            reader, writer = await asyncio.open_connection(*server.address)
            honest.append(writer)
            writer.write(adu(k, "08 0000 0001"))
            await until(lambda: server.pending_requests == 1)
            core.step(1)
            assert await read_adu(reader) == adu(k, "08 0000 0001")
            assert len(server.connections) == 4
        assert server.stats.closed(CloseReason.RECLAIMED) == 6  # 4 silent, then the idlest
        for sock in silent:
            sock.close()
        for w in honest:
            w.close()


async def test_idle_timeout_closes_a_silent_connection_only() -> None:
    core = CountingCore()
    async with ModbusServer(core, port=0, idle_timeout_s=0.2) as server:
        silent_r, _silent_w = await asyncio.open_connection(*server.address)
        reader, writer = await asyncio.open_connection(*server.address)
        for k in range(12):  # one request each 50 ms for 0.6 s
            writer.write(adu(k, "08 0000 0002"))
            await until(lambda: server.pending_requests == 1)
            core.step(1)
            assert await read_adu(reader) == adu(k, "08 0000 0002")
            await asyncio.sleep(0.05)
        assert await asyncio.wait_for(silent_r.read(1), 3) == b""
        assert server.stats.closed(CloseReason.IDLE) == 1
        writer.close()


async def test_accepted_sockets_have_keepalive() -> None:
    core = CountingCore()
    async with ModbusServer(core, port=0) as server:
        _, writer = await asyncio.open_connection(*server.address)
        await until(lambda: len(server.connections) == 1)
        (conn,) = server.connections
        assert conn.transport is not None
        sock = conn.transport.get_extra_info("socket")
        assert sock.getsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE) == 1
        assert sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_KEEPIDLE) == 60
        assert sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_KEEPCNT) == 3
        writer.close()
