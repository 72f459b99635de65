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
        self._at = 0  # first byte not yet returned (the buffer is compacted lazily)
        self._start = 0  # offset of the buffer's first byte in the stream
        self._error: FramingError | None = None

    @property
    def buffered(self) -> int:
        """Bytes held: complete frames not yet returned plus an incomplete ADU."""
        return len(self._buffer) - self._at

    @property
    def has_frame(self) -> bool:
        """True if a complete frame waits in the buffer (one more feed would return it)."""
        buf, at = self._buffer, self._at
        if self._error is not None or len(buf) - at < HEADER_SIZE:
            return False
        length = (buf[at + 4] << 8) | buf[at + 5]
        return not MIN_LENGTH <= length <= MAX_LENGTH or len(buf) - at >= 6 + length

    @property
    def error(self) -> FramingError | None:
        return self._error

    def feed(self, data: bytes, *, limit: int | None = None) -> list[Frame] | FramingError:
        """Add `data`; the complete frames (at most `limit`), or the framing error."""
        if self._error is not None:
            return self._error
        buf = self._buffer
        if data:
            buf += data
        frames: list[Frame] = []
        at = self._at
        unpack = HEADER.unpack_from
        while len(buf) - at >= HEADER_SIZE and (limit is None or len(frames) < limit):
            tid, pid, length, unit = unpack(buf, at)
            if not MIN_LENGTH <= length <= MAX_LENGTH:
                self._error = FramingError(
                    f"MBAP length {length} outside {MIN_LENGTH}-{MAX_LENGTH}", self._start + at
                )
                buf.clear()
                self._at = 0
                return frames or self._error  # frames before the error first; then the error
            end = at + 6 + length
            if len(buf) < end:
                break  # the rest of this ADU is still on its way
            frames.append(Frame(tid, pid, unit, bytes(buf[at + HEADER_SIZE : end])))
            at = end
        if at and (at == len(buf) or 2 * at >= len(buf)):  # compact when half is consumed
            del buf[:at]
            self._start += at
            at = 0
        self._at = at
        return frames
