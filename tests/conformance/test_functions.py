"""Function codes, quantity limits and exception order, case by case, with raw sockets.

Expected bytes are written by hand from the Modbus Application Protocol v1.1b3 (section
numbers cited); spec examples are used where the spec gives one. The MBAP header of each
reply is the request's transaction id, protocol 0, length = 1 + PDU length, the same unit.
"""

from __future__ import annotations

import pytest

from tests.helpers.modbus_client import Client, Target


def h(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", ""))


def reply(client: Client, tid: int, pdu_hex: str) -> bytes:
    """The expected response ADU for a hand-written response PDU."""
    pdu = h(pdu_hex)
    header = tid.to_bytes(2, "big") + b"\x00\x00" + (len(pdu) + 1).to_bytes(2, "big")
    return header + bytes([client.target.unit]) + pdu


def test_write_multiple_then_read_holding(client: Client) -> None:
    # 6.12: the reply echoes start address and quantity.
    assert client.request(1, h("10 0064 0002 04 1234 ABCD")) == reply(client, 1, "10 0064 0002")
    # 6.3: byte count 2×N, then the registers high byte first.
    assert client.request(2, h("03 0064 0002")) == reply(client, 2, "03 04 1234 ABCD")


def test_input_registers_read_the_holding_map(client: Client, target: Target) -> None:
    if not target.ours:
        pytest.skip("FX3U map choice: input registers = holding registers")
    client.request(1, h("10 0066 0002 04 0102 0304"))
    assert client.request(2, h("04 0066 0002")) == reply(client, 2, "04 04 0102 0304")


def test_write_single_register_echoes(client: Client) -> None:
    # 6.6: the normal response is an echo of the request.
    assert client.request(3, h("06 0065 5A5A")) == reply(client, 3, "06 0065 5A5A")
    assert client.request(4, h("03 0065 0001")) == reply(client, 4, "03 02 5A5A")


def test_coils_spec_example(client: Client) -> None:
    # 6.11 example: write 10 coils from address 0x13 with CD 01.
    assert client.request(5, h("0F 0013 000A 02 CD 01")) == reply(client, 5, "0F 0013 000A")
    # 6.1: coil at the start address is the LSB of the first byte; unused bits zero.
    assert client.request(6, h("01 0013 000A")) == reply(client, 6, "01 02 CD 01")
    # 6.5: write single coil echoes; 0x0000 turns coil 0x13 off (bit 0 of CD → CC).
    assert client.request(7, h("05 0013 0000")) == reply(client, 7, "05 0013 0000")
    assert client.request(8, h("01 0013 000A")) == reply(client, 8, "01 02 CC 01")
    assert client.request(9, h("05 0013 FF00")) == reply(client, 9, "05 0013 FF00")
    assert client.request(10, h("01 0013 0003")) == reply(client, 10, "01 01 05")


def test_discrete_inputs_see_m_like_coils(client: Client, target: Target) -> None:
    if not target.ours:
        pytest.skip("FX3U map: discrete inputs 0x0000-0x33FF are the same devices as coils")
    client.request(1, h("0F 0113 000A 02 CD 01"))
    assert client.request(2, h("02 0113 000A")) == reply(client, 2, "02 02 CD 01")


def test_mask_write_spec_example(client: Client) -> None:
    # 6.16 example: current 0x12, AND 0xF2, OR 0x25 → 0x17.
    client.request(11, h("06 0004 0012"))
    assert client.request(12, h("16 0004 00F2 0025")) == reply(client, 12, "16 0004 00F2 0025")
    assert client.request(13, h("03 0004 0001")) == reply(client, 13, "03 02 0017")


def test_read_write_multiple_spec_example(client: Client) -> None:
    # 6.17 example: registers 3..8 hold 00FE 0ACD 0001 0003 000D 00FF.
    client.request(14, h("10 0003 0006 0C 00FE 0ACD 0001 0003 000D 00FF"))
    request = h("17 0003 0006 000E 0003 06 00FF 00FF 00FF")
    expected = reply(client, 15, "17 0C 00FE 0ACD 0001 0003 000D 00FF")
    assert client.request(15, request) == expected
    assert client.request(16, h("03 000E 0003")) == reply(client, 16, "03 06 00FF 00FF 00FF")


def test_read_write_multiple_writes_before_reading(client: Client) -> None:
    # 6.17: "The write operation is performed before the read."
    request = h("17 0020 0002 0020 0002 04 1111 2222")
    assert client.request(17, request) == reply(client, 17, "17 04 1111 2222")


def test_diagnostics_echo(client: Client) -> None:
    # 6.8.1 sub-function 00: return query data, the response echoes the request.
    assert client.request(18, h("08 0000 A537")) == reply(client, 18, "08 0000 A537")


@pytest.mark.parametrize("fc", [0x09, 0x0A, 0x0D, 0x41, 0x7F])
def test_unassigned_function_is_exception_01(client: Client, fc: int) -> None:
    # 7: function code with the high bit set, exception 01.
    pdu = bytes([fc]) + h("0000 0001")
    assert client.request(19, pdu) == reply(client, 19, f"{fc | 0x80:02X} 01")


@pytest.mark.parametrize(
    ("request_hex", "expected_hex"),
    [
        ("01 0000 0000", "81 03"),  # 6.1: 1 ≤ quantity ≤ 0x07D0
        ("01 0000 07D1", "81 03"),
        ("02 0000 0000", "82 03"),  # 6.2: 1 ≤ quantity ≤ 0x07D0
        ("02 0000 07D1", "82 03"),
        ("03 0000 0000", "83 03"),  # 6.3: 1 ≤ quantity ≤ 0x007D
        ("03 0000 007E", "83 03"),
        ("04 0000 0000", "84 03"),  # 6.4
        ("04 0000 007E", "84 03"),
        ("0F 0000 0000 00", "8F 03"),  # 6.11: 1 ≤ quantity ≤ 0x07B0
        ("10 0000 0000 00", "90 03"),  # 6.12: 1 ≤ quantity ≤ 0x007B
        ("10 0000 007C F8", "90 03"),
        ("17 0000 0000 0000 0001 02 0000", "97 03"),  # 6.17: read 1..0x7D
        ("17 0000 007E 0000 0001 02 0000", "97 03"),
        ("17 0000 0001 0000 0000 00", "97 03"),  # write 1..0x79
        ("17 0000 0001 0000 007A F4", "97 03"),
    ],
)
def test_quantity_limits(client: Client, request_hex: str, expected_hex: str) -> None:
    assert client.request(20, h(request_hex)) == reply(client, 20, expected_hex)


def test_largest_quantities_are_served(client: Client) -> None:
    coils = client.request(21, h("01 0000 07D0"))
    assert coils[7:9] == h("01 FA") and len(coils) == 7 + 2 + 250
    registers = client.request(22, h("03 0000 007D"))
    assert registers[7:9] == h("03 FA") and len(registers) == 7 + 2 + 250
    write_coils = h("0F 0000 07B0 F6") + bytes(246)
    assert client.request(23, write_coils) == reply(client, 23, "0F 0000 07B0")
    write_regs = h("10 0000 007B F6") + bytes(246)
    assert client.request(24, write_regs) == reply(client, 24, "10 0000 007B")
    rw = h("17 0000 007D 0000 0079 F2") + bytes(242)
    answer = client.request(25, rw)
    assert answer[7:9] == h("17 FA") and len(answer) == 7 + 2 + 250


@pytest.mark.parametrize("value", ["0001", "00FF", "FFFF", "1234", "FF01"])
def test_write_coil_value_must_be_on_or_off(client: Client, value: str) -> None:
    # 6.5: only 0xFF00 (ON) and 0x0000 (OFF) are legal; else exception 03.
    assert client.request(26, h(f"05 0013 {value}")) == reply(client, 26, "85 03")


@pytest.mark.parametrize(
    "request_hex",
    [
        "0F 0013 000A 01 CD",  # 10 coils need 2 bytes
        "0F 0013 000A 03 CD 01 00",
        "0F 0013 000A 02 CD",  # byte count 2 but only 1 byte follows
        "10 0064 0002 03 1234 AB",  # 2 registers need 4 bytes
        "10 0064 0002 04 1234",  # byte count 4 but only 2 bytes follow
        "17 0000 0001 0064 0001 04 1234 5678",
    ],
)
def test_byte_count_must_match_quantity(client: Client, request_hex: str) -> None:
    pdu = h(request_hex)
    assert client.request(27, pdu) == reply(client, 27, f"{pdu[0] | 0x80:02X} 03")


def test_illegal_addresses(client: Client, target: Target) -> None:
    reg, coil = f"{target.bad_register:04X}", f"{target.bad_coil:04X}"
    cases = [
        (f"01 {coil} 0001", "81 02"),
        (f"03 {reg} 0001", "83 02"),
        ("03 FFFF 0002", "83 02"),  # runs past 0xFFFF
        (f"04 {reg} 0001", "84 02"),
        (f"05 {coil} FF00", "85 02"),
        (f"06 {reg} 0001", "86 02"),
        (f"0F {coil} 0001 01 01", "8F 02"),
        (f"10 {reg} 0001 02 0001", "90 02"),
        (f"16 {reg} 00F2 0025", "96 02"),
        (f"17 {reg} 0001 0000 0001 02 0001", "97 02"),
        (f"17 0000 0001 {reg} 0001 02 0001", "97 02"),
    ]
    for tid, (request_hex, expected_hex) in enumerate(cases, start=100):
        assert client.request(tid, h(request_hex)) == reply(client, tid, expected_hex), request_hex


def test_exception_order(client: Client, target: Target) -> None:
    # State diagrams of section 6: function (01) before quantity/value (03) before address (02).
    reg, coil = f"{target.bad_register:04X}", f"{target.bad_coil:04X}"
    cases = [
        (f"09 {reg} 0000", "89 01"),
        (f"03 {reg} 0000", "83 03"),
        ("03 FFFF 007E", "83 03"),
        (f"05 {coil} 1234", "85 03"),
        (f"0F {coil} 000A 01 CD", "8F 03"),
        (f"10 {reg} 0002 03 1234 AB", "90 03"),
    ]
    for tid, (request_hex, expected_hex) in enumerate(cases, start=200):
        assert client.request(tid, h(request_hex)) == reply(client, tid, expected_hex), request_hex
