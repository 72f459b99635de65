"""The server in lockstep: the test steps the core itself, so END is exactly where it says.

Requests wait in the queue until a scan ENDs; the test then sees the write applied and the
reply arrive. Waiting loops only wait for loopback I/O; nothing asserts a duration.
"""

from __future__ import annotations

import asyncio
import struct
from collections.abc import Callable

import pytest

from protocols.modbus_server import CloseReason, ModbusServer, UnitIdPolicy, serve
from protocols.pacing import CellRuntime, CountingCore


def adu(tid: int, pdu_hex: str, unit: int = 1) -> bytes:
    pdu = bytes.fromhex(pdu_hex.replace(" ", ""))
    return struct.pack(">HHHB", tid, 0, len(pdu) + 1, unit) + pdu


async def until(condition: Callable[[], bool]) -> None:
    for _ in range(2000):
        if condition():
            return
        await asyncio.sleep(0.001)
    raise AssertionError("condition not reached")


async def read_adu(reader: asyncio.StreamReader) -> bytes:
    header = await asyncio.wait_for(reader.readexactly(7), 2)
    return header + await reader.readexactly(struct.unpack(">H", header[4:6])[0] - 1)


async def test_request_takes_effect_at_end_of_scan() -> None:
    core = CountingCore(first=1000)
    async with ModbusServer(core, port=0) as server:
        reader, writer = await asyncio.open_connection(*server.address)
        writer.write(adu(7, "06 0064 1234"))
        await until(lambda: server.pending_requests == 1)
        assert core.memory.get_word("D", 100) == 0  # mid-scan: not applied yet
        with pytest.raises(TimeoutError):
            await asyncio.wait_for(reader.read(1), 0.05)  # and not answered yet
        core.step(1)
        assert core.memory.get_word("D", 100) == 0x1234
        assert await read_adu(reader) == adu(7, "06 0064 1234")
        writer.close()


async def test_reads_see_one_scan_and_arrival_order() -> None:
    core = CountingCore(first=1000, copies=10)
    async with ModbusServer(core, port=0, end_budget_ns=10**9) as server:
        r1, w1 = await asyncio.open_connection(*server.address)
        r2, w2 = await asyncio.open_connection(*server.address)
        core.step(41)
        w1.write(adu(1, "06 0064 0001") + adu(2, "03 03E8 000A"))
        await until(lambda: server.pending_requests == 2)
        w2.write(adu(3, "03 0064 0001"))
        await until(lambda: server.pending_requests == 3)
        core.step(1)  # scan 42 writes 42 = 0x2A into D1000-D1009, then END serves all three
        assert await read_adu(r1) == adu(1, "06 0064 0001")
        assert await read_adu(r1) == adu(2, "03 14" + " 002A" * 10)
        assert await read_adu(r2) == adu(3, "03 02 0001")  # sees the write queued before it
        w1.close()
        w2.close()


async def test_report_slave_id_reads_the_run_flag() -> None:
    core = CountingCore()
    async with ModbusServer(core, port=0) as server:
        reader, writer = await asyncio.open_connection(*server.address)
        core.running = False
        writer.write(adu(1, "11"))
        await until(lambda: server.pending_requests == 1)
        core.step(1)
        assert await read_adu(reader) == adu(1, "11 02 F3 00")
        writer.close()


async def test_gateway_exception_policy_and_station() -> None:
    core = CountingCore()
    server = ModbusServer(core, port=0, station=7, unit_policy=UnitIdPolicy.GATEWAY_EXCEPTION)
    async with server:
        reader, writer = await asyncio.open_connection(*server.address)
        writer.write(adu(1, "08 0000 0001", unit=7) + adu(2, "03 0000 0001", unit=1))
        await until(lambda: server.pending_requests == 2)
        core.step(1)
        assert await read_adu(reader) == adu(1, "08 0000 0001", unit=7)
        assert await read_adu(reader) == adu(2, "83 0B", unit=1)  # spec: 0B, target failed
        writer.close()


async def test_at_the_connection_cap_the_idlest_connection_makes_room() -> None:
    core = CountingCore()
    async with ModbusServer(core, port=0, max_connections=2) as server:
        r0, w0 = await asyncio.open_connection(*server.address)
        r1, w1 = await asyncio.open_connection(*server.address)
        await until(lambda: len(server.connections) == 2)
        w1.write(adu(1, "08 0000 00AA"))  # connection 1 is active, 0 idle since it opened
        await until(lambda: server.pending_requests == 1)
        core.step(1)
        assert await read_adu(r1) == adu(1, "08 0000 00AA")
        r2, w2 = await asyncio.open_connection(*server.address)
        assert await asyncio.wait_for(r0.read(1), 2) == b""  # the idlest was closed
        w2.write(adu(2, "08 0000 00BB"))
        w1.write(adu(3, "08 0000 00CC"))
        await until(lambda: server.pending_requests == 2)
        core.step(1)
        assert await read_adu(r2) == adu(2, "08 0000 00BB")
        assert await read_adu(r1) == adu(3, "08 0000 00CC")
        assert server.stats.closed(CloseReason.RECLAIMED) == 1
        for w in (w0, w1, w2):
            w.close()


async def test_many_pipelined_requests_survive_backpressure() -> None:
    core = CountingCore()
    async with ModbusServer(core, port=0, max_pending=4) as server:
        reader, writer = await asyncio.open_connection(*server.address)
        for tid in range(50):
            writer.write(adu(tid, f"08 0000 {tid:04X}"))
            await writer.drain()
        for tid in range(50):
            while True:
                try:
                    answer = await asyncio.wait_for(read_adu(reader), 0.01)
                    break
                except TimeoutError:
                    core.step(1)
            assert answer == adu(tid, f"08 0000 {tid:04X}")
        writer.close()


async def test_serve_runs_and_stops_on_cancel() -> None:
    core = CountingCore()
    bound: list[tuple[str, int]] = []
    task = asyncio.create_task(
        serve(CellRuntime(core, speed=1.0), port=0, on_listening=bound.append)
    )
    await until(lambda: bool(bound))
    reader, writer = await asyncio.open_connection(*bound[0])
    writer.write(adu(9, "03 0000 0001"))
    answer = await read_adu(reader)
    assert answer[:9] == bytes.fromhex("0009 0000 0005 01 03 02")
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    assert core.end_services == []  # the END hook is removed on the way out
    writer.close()
