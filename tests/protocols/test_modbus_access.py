"""Opt-in access control: --read-only answers 01, --writable contract answers 02 outside the
register contract's HMI → PLC devices (after the spec's 03 checks), --allow-from refuses peers
at accept. Addresses are docs/modbus.md's (coil n = Mn, register n = Dn for n < 8000)."""

from __future__ import annotations

import asyncio

import pytest

from emulator.plc.devices import DeviceMemory
from protocols.modbus_access import AccessPolicy, WriteScope, parse_networks
from protocols.modbus_pdu import handle_pdu
from protocols.modbus_server import CloseReason, ModbusServer
from protocols.pacing import CountingCore
from tests.protocols.test_server import adu, read_adu, until

READ_ONLY = AccessPolicy(read_only=True)
CONTRACT = AccessPolicy(writable=WriteScope.CONTRACT)


def ask(pdu_hex: str, access: AccessPolicy, memory: DeviceMemory | None = None) -> str:
    memory = memory if memory is not None else DeviceMemory()
    pdu = bytes.fromhex(pdu_hex.replace(" ", ""))
    return handle_pdu(pdu, memory, running=True, access=access).hex(" ").upper()


@pytest.mark.parametrize(
    "pdu",
    ["05 000A FF00", "06 0064 0001", "0F 000A 0001 01 01", "10 0064 0001 02 0001",
     "16 0064 FFFF 0000", "17 0000 0001 0064 0001 02 0001"],
)  # fmt: skip
def test_read_only_refuses_every_write_function_with_01(pdu: str) -> None:
    memory = DeviceMemory()
    assert ask(pdu, READ_ONLY, memory) == f"{int(pdu[:2], 16) | 0x80:02X} 01"
    assert memory.get_word("D", 100) == 0 and memory.m[10] == 0


def test_read_only_still_reads() -> None:
    memory = DeviceMemory()
    memory.d[100] = 0x1234
    assert ask("03 0064 0001", READ_ONLY, memory) == "03 02 12 34"


@pytest.mark.parametrize(
    ("pdu", "answer"),
    [
        ("05 000A FF00", "05 00 0A FF 00"),  # M10 cmd_home
        ("05 0010 FF00", "05 00 10 FF 00"),  # M16 cmd_stop
        ("05 0014 FF00", "85 02"),  # M20 st_homed: status, not writable
        ("05 0014 1234", "85 03"),  # a bad value is 03 before the address (spec order)
        ("0F 000A 0007 01 7F", "0F 00 0A 00 07"),  # M10-M16
        ("0F 0009 0008 01 FF", "8F 02"),  # M9-M16
        ("06 0064 0001", "06 00 64 00 01"),  # D100 target_x low word
        ("10 0064 0008 10" + " 0001" * 8, "10 00 64 00 08"),  # D100-D107 targets
        ("10 00C8 0008 10" + " 0001" * 8, "10 00 C8 00 08"),  # D200-D207 frequencies
        ("06 01F4 0000", "06 01 F4 00 00"),  # D500 boxes_placed (the HMI zeroes it)
        ("10 0064 0009 12" + " 0001" * 9, "90 02"),  # D100-D108
        ("06 0000 0001", "86 02"),  # D0
        ("06 1F40 0001", "86 02"),  # D8000
        ("06 2478 FFFF", "86 02"),  # packed M0-M15: 16 devices, most outside the contract
        ("16 0064 FFFF 0000", "16 00 64 FF FF 00 00"),  # mask write of D100
        ("16 0000 FFFF 0000", "96 02"),  # mask write of D0: outside
        ("17 0000 0001 00C8 0001 02 0005", "17 02 00 00"),  # read D0, write D200
        ("17 0000 0001 0000 0001 02 0005", "97 02"),  # write D0
    ],
)
def test_contract_scope(pdu: str, answer: str) -> None:
    assert ask(pdu, CONTRACT) == answer


def test_contract_scope_reads_anything() -> None:
    assert ask("01 0014 0001", CONTRACT) == "01 01 00"


def test_parse_networks_names_the_bad_part() -> None:
    assert [str(n) for n in parse_networks("10.0.0.0/8, 192.168.1.7")] == [
        "10.0.0.0/8",
        "192.168.1.7/32",
    ]
    with pytest.raises(ValueError, match=r"'10\.0\.0\.300' is not an IP address"):
        parse_networks("10.0.0.0/8,10.0.0.300")


def test_admits_ipv4_mapped_and_refuses_others() -> None:
    policy = AccessPolicy(allow_from=parse_networks("127.0.0.0/8"))
    assert policy.admits("127.0.0.1") and policy.admits("::ffff:127.0.0.5")
    assert not policy.admits("10.1.2.3") and not policy.admits("::1")


async def test_allow_from_refuses_at_accept_on_a_real_socket() -> None:
    core = CountingCore()
    policy = AccessPolicy(allow_from=parse_networks("10.0.0.0/8"))
    async with ModbusServer(core, port=0, access=policy) as server:
        reader, writer = await asyncio.open_connection(*server.address)
        writer.write(adu(1, "08 0000 0001"))
        assert await asyncio.wait_for(reader.read(1), 2) == b""
        assert server.stats.closed(CloseReason.NOT_ALLOWED) == 1 and not server.connections
        writer.close()
    allowed = AccessPolicy(allow_from=parse_networks("127.0.0.0/8"), read_only=True)
    async with ModbusServer(core, port=0, access=allowed) as server:
        reader, writer = await asyncio.open_connection(*server.address)
        writer.write(adu(2, "06 0064 0001"))
        await until(lambda: server.pending_requests == 1)
        core.step(1)
        assert await read_adu(reader) == adu(2, "86 01")
        writer.close()
