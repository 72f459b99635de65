"""The FX3U-485ADP-MB's diagnostics over TCP (FC07, FC08 sub-functions, FC0B, FC0C), on a real
loopback socket with the core stepped by the test. Expected bytes are written from the Modbus
Application Protocol v1.1b3 (6.7-6.10); counts are what the test itself sent."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator

import pytest

from emulator.plc.devices import DeviceMemory
from protocols.modbus_diag import Diagnostics
from protocols.modbus_pdu import handle_pdu
from protocols.modbus_server import ModbusServer
from protocols.pacing import CountingCore
from tests.protocols.test_server import adu, read_adu, until


class Link:
    """One connection; `ask` sends a request, runs one END, and returns the reply (or None)."""

    def __init__(self, server: ModbusServer, core: CountingCore) -> None:
        self.server, self.core = server, core
        self.tid = 0

    async def open(self) -> Link:
        self.reader, self.writer = await asyncio.open_connection(*self.server.address)
        return self

    async def ask(self, pdu_hex: str, unit: int = 1) -> str | None:
        self.tid += 1
        diag = self.server.diagnostics
        seen = diag.bus_messages
        self.writer.write(adu(self.tid, pdu_hex, unit))
        await until(lambda: diag.bus_messages != seen)  # counted as it is parsed
        self.core.step(1)
        try:
            answer = await asyncio.wait_for(read_adu(self.reader), 0.2)
        except TimeoutError:
            return None
        assert answer[:2] == self.tid.to_bytes(2, "big")
        return answer[7:].hex(" ").upper()


@pytest.fixture
async def link() -> AsyncIterator[Link]:
    core = CountingCore()
    async with ModbusServer(core, port=0) as server:
        yield await Link(server, core).open()


def ask(pdu_hex: str, memory: DeviceMemory | None = None, diag: Diagnostics | None = None) -> str:
    pdu = bytes.fromhex(pdu_hex.replace(" ", ""))
    return handle_pdu(pdu, memory or DeviceMemory(), running=True, diag=diag).hex(" ").upper()


def test_fc07_reads_the_error_flags_m8060_to_m8067() -> None:
    memory = DeviceMemory()
    memory.m[8061] = 1  # PLC hardware error
    memory.m[8067] = 1  # operation error
    assert ask("07", memory) == "07 82"
    assert ask("07 00") == "87 03"


@pytest.mark.parametrize(
    ("pdu", "answer"),
    [
        ("08 0002 0000", "08 00 02 00 00"),  # diagnostic register
        ("08 0002 0001", "88 03"),  # data must be 0000
        ("08 0003 0D00", "08 00 03 0D 00"),  # ASCII delimiter CR
        ("08 0003 0D01", "88 03"),
        ("08 0001 1234", "88 03"),  # restart: 0000 or FF00 only
        ("08 0005 0000", "88 01"),  # not in the FX3U's list
        ("08 0013 0000", "88 01"),
        ("08 0014 0000", "88 01"),  # clear overrun counter: not in the list either
        ("08 0010 0000", "08 00 10 00 00"),  # NAK count: never
        ("08 0011 0000", "08 00 11 00 00"),  # busy count: never
        ("08 0012 0000", "08 00 12 00 00"),  # character overrun count: never
        ("08 000B", "88 03"),
    ],
)
def test_fc08_sub_functions(pdu: str, answer: str) -> None:
    assert ask(pdu) == answer


async def test_counters_count_what_the_server_saw(link: Link) -> None:
    assert await link.ask("03 0000 0001") == "03 02 00 00"
    assert await link.ask("03 0000 0000") == "83 03"  # an exception
    assert await link.ask("03 0000 0001", unit=9) is None  # another station: bus only
    assert await link.ask("08 000B 0000") == "08 00 0B 00 04"  # bus messages: 4 incl. this
    assert await link.ask("08 000E 0000") == "08 00 0E 00 04"  # ours: 1, 2, 4 and this
    assert await link.ask("08 000D 0000") == "08 00 0D 00 01"  # exceptions
    assert await link.ask("08 000F 0000") == "08 00 0F 00 00"  # no response
    assert await link.ask("0B") == "0B 00 00 00 05"  # completed, no exception: 1, 4, 5, 6, 7
    assert await link.ask("08 000A 0000") == "08 00 0A 00 00"  # clear
    assert await link.ask("08 000B 0000") == "08 00 0B 00 01"
    assert await link.ask("0B") == "0B 00 00 00 02"  # after the clear: the 0A itself, the 08 000B


async def test_listen_only_stops_every_reply_until_restart(link: Link) -> None:
    assert await link.ask("06 0064 0001") == "06 00 64 00 01"
    assert await link.ask("08 0004 0000") is None  # spec: no response
    assert await link.ask("06 0064 0002") is None  # not answered
    assert link.core.memory.get_word("D", 100) == 1  # and not executed
    other = await Link(link.server, link.core).open()  # other connections too
    assert await other.ask("08 0000 1234") is None
    assert await link.ask("08 0001 0000") is None  # restart leaves listen-only, no reply
    assert await link.ask("06 0064 0003") == "06 00 64 00 03"
    assert link.core.memory.get_word("D", 100) == 3


async def test_event_log_format(link: Link) -> None:
    assert await link.ask("08 0001 FF00") == "08 00 01 FF 00"  # restart, clearing the log
    assert await link.ask("03 0000 0001") == "03 02 00 00"
    assert await link.ask("03 0000 0000") == "83 03"
    # 0C: byte count, status 0000, event count, message count, events (most recent first):
    # receive 0x80 (this request), send-with-read-exception 0x41, receive 0x80, send 0x40,
    # receive 0x80, restart 0x00 (the log was cleared, then the restart logged)
    answer = await link.ask("0C")
    assert answer == "0C 0C 00 00 00 01 00 03 80 41 80 40 80 00"
