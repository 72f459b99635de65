"""MBAP framing as a pure decoder: bytes in, frames or an explicit error out (after h11's
ReceiveBuffer). No socket, no clock: the asyncio protocol in `modbus_server` owns those.

Rules (Modbus TCP implementation guide v1.0b, section 3.1.3): the header is transaction id,
protocol id, length, unit id (7 bytes, big-endian); length counts the unit id and the PDU, so
2-254 (an ADU of at most 260 bytes). A length outside 2-254 cannot be resynchronised on a byte
stream: the decoder returns a `FramingError` and stays failed. Protocol ids other than 0 are
returned as frames too; the server drops them (the guide: not Modbus, no reply).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

HEADER = struct.Struct(">HHHB")  # transaction id, protocol id, length, unit id
HEADER_SIZE = 7
MIN_LENGTH = 2  # unit id + a function code
MAX_LENGTH = 254  # unit id + a PDU of at most 253 bytes (ADU ≤ 260)


@dataclass(frozen=True, slots=True)
class Frame:
    """One complete ADU: the header fields and the PDU (function code first)."""

    transaction_id: int
    protocol_id: int
    unit_id: int
    pdu: bytes


@dataclass(frozen=True, slots=True)
class FramingError:
    """The stream broke the MBAP rules at byte `offset` (counted from the stream's start)."""

    reason: str
    offset: int


def encode(transaction_id: int, unit_id: int, pdu: bytes) -> bytes:
    """A response ADU (protocol id 0) around `pdu`."""
    return HEADER.pack(transaction_id, 0, len(pdu) + 1, unit_id) + pdu


class MbapDecoder:
    """Splits a Modbus TCP byte stream into frames.

    `feed(data, limit=n)` appends `data` and returns at most `n` complete frames (all of them
    when `limit` is None); frames beyond the limit stay buffered and come out of the next feed,
    which may be `feed(b"")`. A framing error is returned by the feed that meets it (or, if
    that feed also completed frames before it, by the next one; `error` shows it at once);
    after it every feed returns that same error.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._start = 0  # offset of the buffer's first byte in the stream
        self._error: FramingError | None = None

    @property
    def buffered(self) -> int:
        """Bytes held: complete frames not yet returned plus an incomplete ADU."""
        return len(self._buffer)

    @property
    def has_frame(self) -> bool:
        """True if a complete frame waits in the buffer (one more feed would return it)."""
        buf = self._buffer
        if self._error is not None or len(buf) < HEADER_SIZE:
            return False
        length = (buf[4] << 8) | buf[5]
        return not MIN_LENGTH <= length <= MAX_LENGTH or len(buf) >= 6 + length

    @property
    def error(self) -> FramingError | None:
        return self._error

    def feed(self, data: bytes, *, limit: int | None = None) -> list[Frame] | FramingError:
        """Add `data`; the complete frames (at most `limit`), or the framing error."""
        if self._error is not None:
            return self._error
        buf = self._buffer
        buf += data
        frames: list[Frame] = []
        consumed = 0
        unpack = HEADER.unpack_from
        while len(buf) - consumed >= HEADER_SIZE and (limit is None or len(frames) < limit):
            tid, pid, length, unit = unpack(buf, consumed)
            if not MIN_LENGTH <= length <= MAX_LENGTH:
                self._error = FramingError(
                    f"MBAP length {length} outside {MIN_LENGTH}-{MAX_LENGTH}",
                    self._start + consumed,
                )
                buf.clear()
                return frames or self._error  # frames before the error first; then the error
            end = consumed + 6 + length
            if len(buf) < end:
                break  # the rest of this ADU is still on its way
            frames.append(Frame(tid, pid, unit, bytes(buf[consumed + HEADER_SIZE : end])))
            consumed = end
        if consumed:
            del buf[:consumed]
            self._start += consumed
        return frames
