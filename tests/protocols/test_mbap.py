"""The MBAP decoder from hex fixtures, no socket: bytes in, frames or an explicit error out.

Expected frames are written from the Modbus TCP implementation guide's header layout
(transaction id, protocol id, length = unit id + PDU, unit id), not from the decoder."""

from __future__ import annotations

import pytest

from protocols.mbap import Frame, FramingError, MbapDecoder, encode


def h(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", ""))


READ = h("0001 0000 0006 01 03 0064 0002")  # FC03, 2 registers at 100
READ_FRAME = Frame(1, 0, 1, h("03 0064 0002"))


def test_one_whole_adu_gives_one_frame() -> None:
    assert MbapDecoder().feed(READ) == [READ_FRAME]


def test_byte_by_byte_gives_the_frame_only_at_its_last_byte() -> None:
    decoder = MbapDecoder()
    for byte in READ[:-1]:
        assert decoder.feed(bytes((byte,))) == []
    assert decoder.buffered == len(READ) - 1
    assert decoder.feed(READ[-1:]) == [READ_FRAME]
    assert decoder.buffered == 0


def test_several_adus_and_a_split_one_in_one_feed() -> None:
    second = h("ABCD 0000 0003 FF 83 02")
    third = h("0003 0000 0002 07 11")
    decoder = MbapDecoder()
    assert decoder.feed(READ + second + third[:4]) == [
        READ_FRAME,
        Frame(0xABCD, 0, 0xFF, h("83 02")),
    ]
    assert decoder.feed(third[4:]) == [Frame(3, 0, 7, h("11"))]


def test_protocol_id_is_reported_not_judged() -> None:
    assert MbapDecoder().feed(h("0009 0001 0002 01 11")) == [Frame(9, 1, 1, h("11"))]


def test_limit_keeps_frames_buffered_for_the_next_feed() -> None:
    decoder = MbapDecoder()
    stream = b"".join(encode(tid, 1, h("08 0000") + tid.to_bytes(2, "big")) for tid in range(5))
    first = decoder.feed(stream, limit=2)
    assert [f.transaction_id for f in first] == [0, 1]  # type: ignore[union-attr]
    assert decoder.has_frame
    assert decoder.feed(b"", limit=0) == []
    rest = decoder.feed(b"")
    assert [f.transaction_id for f in rest] == [2, 3, 4]  # type: ignore[union-attr]
    assert not decoder.has_frame and decoder.buffered == 0


@pytest.mark.parametrize("length", [0x0000, 0x0001, 0x00FF, 0xFFFF])
def test_impossible_length_is_an_error_that_stays(length: int) -> None:
    decoder = MbapDecoder()
    bad = h(f"0005 0000 {length:04X} 01 03 0000 0001")
    result = decoder.feed(bad)
    assert result == FramingError(f"MBAP length {length} outside 2-254", 0)
    assert decoder.feed(READ) == result  # a broken stream is not resynchronised


def test_frames_before_a_bad_header_come_first_then_the_error() -> None:
    decoder = MbapDecoder()
    assert decoder.feed(READ + h("0002 0000 0000 01")) == [READ_FRAME]
    assert decoder.error == FramingError("MBAP length 0 outside 2-254", len(READ))
    assert decoder.feed(b"") == decoder.error


def test_error_offset_counts_from_the_stream_start() -> None:
    decoder = MbapDecoder()
    decoder.feed(READ)
    decoder.feed(READ)
    assert decoder.feed(h("0003 0000 0100 01")) == FramingError(
        "MBAP length 256 outside 2-254", 2 * len(READ)
    )


def test_longest_adu_260_bytes() -> None:
    pdu = h("10 0000 007B F6") + bytes(246)  # FC10, 123 registers: 252-byte PDU
    adu = h("0001 0000 00FE 01") + pdu + bytes(1)  # length 254: PDU of 253 bytes
    frames = MbapDecoder().feed(adu)
    assert frames == [Frame(1, 0, 1, pdu + bytes(1))]
    assert len(adu) == 260


def test_encode_writes_length_as_unit_plus_pdu() -> None:
    assert encode(0x1234, 0x11, h("03 02 BEEF")) == h("1234 0000 0005 11 03 02 BEEF")
