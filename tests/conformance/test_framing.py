"""MBAP framing (Modbus TCP implementation guide v1.0b): transaction ids, pipelining, segment
boundaries, protocol id, lying length fields and unit ids, with hand-written ADUs.

A few cases sleep a few milliseconds between sends so the bytes leave as separate TCP
segments; none asserts a duration.
"""

from __future__ import annotations

import threading
import time

import pytest

from tests.helpers.modbus_client import Client, Target


def h(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", ""))


def prime(client: Client) -> None:
    """D150 = 0xBEEF (our map; register 150 on any server) for the reads below."""
    assert client.request(0x0FFF, h("06 0096 BEEF"))[7:] == h("06 0096 BEEF")


@pytest.mark.parametrize("tid", [0x0000, 0x0001, 0x1234, 0x8000, 0xFFFF])
def test_transaction_id_is_echoed(client: Client, tid: int) -> None:
    prime(client)
    u = f"{client.target.unit:02X}"
    adu = h(f"{tid:04X} 0000 0006 {u} 03 0096 0001")
    client.send(adu)
    assert client.recv_adu() == h(f"{tid:04X} 0000 0005 {u} 03 02 BEEF")


def test_pipelined_requests_all_answered_in_order(client: Client) -> None:
    u = f"{client.target.unit:02X}"
    # Eight requests in one segment: writes and the reads of what they wrote, in order.
    requests = b"".join(
        h(f"{0x2000 + i:04X} 0000 0006 {u} 06 {0x00A0 + i:04X} {0x1110 * (i + 1):04X}")
        + h(f"{0x3000 + i:04X} 0000 0006 {u} 03 {0x00A0 + i:04X} 0001")
        for i in range(4)
    )
    client.send(requests)
    for i in range(4):
        write = h(f"{0x2000 + i:04X} 0000 0006 {u} 06 {0x00A0 + i:04X} {0x1110 * (i + 1):04X}")
        assert client.recv_adu() == write
        read = h(f"{0x3000 + i:04X} 0000 0005 {u} 03 02 {0x1110 * (i + 1):04X}")
        assert client.recv_adu() == read


def test_two_adus_in_one_segment(client: Client) -> None:
    prime(client)
    u = f"{client.target.unit:02X}"
    client.send(h(f"0101 0000 0006 {u} 03 0096 0001  0102 0000 0006 {u} 08 0000 1234"))
    assert client.recv_adu() == h(f"0101 0000 0005 {u} 03 02 BEEF")
    assert client.recv_adu() == h(f"0102 0000 0006 {u} 08 0000 1234")


def test_one_adu_split_across_segments(client: Client) -> None:
    prime(client)
    u = f"{client.target.unit:02X}"
    adu = h(f"0201 0000 0006 {u} 03 0096 0001")
    for piece in (adu[:3], adu[3:7], adu[7:9], adu[9:]):
        client.send(piece)
        time.sleep(0.01)
    assert client.recv_adu() == h(f"0201 0000 0005 {u} 03 02 BEEF")


def test_boundary_inside_the_second_of_two_adus(client: Client) -> None:
    prime(client)
    u = f"{client.target.unit:02X}"
    both = h(f"0301 0000 0006 {u} 03 0096 0001  0302 0000 0006 {u} 03 0096 0001")
    client.send(both[:17])
    time.sleep(0.01)
    client.send(both[17:])
    assert client.recv_adu() == h(f"0301 0000 0005 {u} 03 02 BEEF")
    assert client.recv_adu() == h(f"0302 0000 0005 {u} 03 02 BEEF")


def test_nonzero_protocol_id_is_discarded(client: Client) -> None:
    prime(client)
    u = f"{client.target.unit:02X}"
    # Guide 3.1.3: a protocol id other than 0 (Modbus) is not answered; the next ADU is.
    client.send(h(f"0401 0001 0006 {u} 03 0096 0001  0402 0000 0006 {u} 03 0096 0001"))
    assert client.recv_adu() == h(f"0402 0000 0005 {u} 03 02 BEEF")
    client.send(h(f"0403 ABCD 0006 {u} 03 0096 0001"))
    assert client.silent_for(0.3)


def still_serving(target: Target) -> None:
    other = Client(target)
    try:
        u = f"{target.unit:02X}"
        assert other.request(0x0601, h("08 0000 C0DE")) == h(f"0601 0000 0006 {u} 08 0000 C0DE")
    finally:
        other.close()


def test_length_too_short(client: Client, target: Target) -> None:
    u = f"{target.unit:02X}"
    # Length 4 leaves the PDU "03 00 00": its implied length is wrong → exception 03 (7).
    client.send(h(f"0501 0000 0004 {u} 03 0000 0001"))
    assert client.recv_adu() == h(f"0501 0000 0003 {u} 83 03")
    still_serving(target)


def test_length_too_long_does_not_stall_others(client: Client, target: Target) -> None:
    u = f"{target.unit:02X}"
    client.send(h(f"0502 0000 0014 {u} 03 0000 0001"))  # promises 19 PDU bytes, sends 5
    still_serving(target)
    assert client.silent_for(0.1)
    if target.ours:  # our choice: an ADU incomplete for frame_timeout_s closes the connection
        assert client.closed_by_server(within_s=3.0)
    still_serving(target)


@pytest.mark.parametrize("length", [0x0000, 0x0001, 0x00FF, 0x0100, 0xFFFF])
def test_impossible_length_is_not_answered(client: Client, target: Target, length: int) -> None:
    u = f"{target.unit:02X}"
    client.send(h(f"0503 0000 {length:04X} {u} 03 0000 0001") + bytes(min(length, 300)))
    assert client.silent_for(0.3)
    if target.ours:  # our choice: the stream cannot be resynchronised, so it is closed
        assert client.closed_by_server(within_s=3.0)
    still_serving(target)


@pytest.mark.parametrize("unit", [0x00, 0xFF, None])
def test_unit_ids_answered_and_echoed(client: Client, target: Target, unit: int | None) -> None:
    prime(client)
    u = f"{target.unit if unit is None else unit:02X}"
    client.send(h(f"0701 0000 0006 {u} 03 0096 0001"))
    assert client.recv_adu() == h(f"0701 0000 0005 {u} 03 02 BEEF")


def test_other_unit_ids_are_ignored(client: Client, target: Target) -> None:
    if not target.ours:
        pytest.skip("unit-id policy is ours (docs/modbus.md): other units get no reply")
    prime(client)
    u = f"{target.unit:02X}"
    other = (target.unit + 1) % 0xFF or 2
    client.send(h(f"0801 0000 0006 {other:02X} 03 0096 0001"))
    assert client.silent_for(0.3)
    client.send(h(f"0802 0000 0006 {u} 03 0096 0001"))  # the stream is still in step
    assert client.recv_adu() == h(f"0802 0000 0005 {u} 03 02 BEEF")


def test_sixteen_concurrent_clients(target: Target) -> None:
    errors: list[str] = []

    def worker(n: int) -> None:
        c = Client(target)
        try:
            u = f"{target.unit:02X}"
            register = f"{0x0180 + n:04X}"
            for i in range(20):
                value = f"{(n << 8) | i:04X}"
                tid = f"{(n << 8) | i:04X}"
                write = h(f"{tid} 0000 0006 {u} 06 {register} {value}")
                c.send(write)
                if c.recv_adu() != write:
                    errors.append(f"client {n} write {i}")
                if c.request((n << 8) | i, h(f"03 {register} 0001"))[9:] != h(value):
                    errors.append(f"client {n} read {i}")
        finally:
            c.close()

    threads = [threading.Thread(target=worker, args=(n,)) for n in range(16)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert errors == []
