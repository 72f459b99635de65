"""Serial-line diagnostics of the FX3U-485ADP-MB over TCP: FC07, FC08 sub-functions, FC0B, FC0C.

The manual (JY997D26201, M) lists FC07, FC08 sub 00-04 and 0A-12, FC0B and FC0C. Their
meaning follows the Modbus Application Protocol v1.1b3 (6.7, 6.8, 6.9, 6.10). One
`Diagnostics` per server, as a serial slave has one port: its counters count what the server
really saw on all connections, 16-bit, wrapping. Listen-only mode (FC08 sub 04) is
server-wide: requests are counted and logged but neither executed nor answered, until FC08 sub
01 (itself not answered) or a process restart. docs/modbus.md says which serial notions keep a
meaning over TCP and what the others return.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

EVENT_LOG_SIZE = 64  # spec 6.10: at most 64 event bytes, most recent first
EXCEPTION_STATUS_FIRST_M = 8060  # R (recalled): FC07 bit n = M8060 + n (the error flags)
DIAGNOSTIC_REGISTER = 0x0000  # R (ours): no FX3U meaning found; always 0

# Event bytes (spec 6.10)
RECEIVE = 0x80  # + 0x20 while in listen-only mode, + 0x40 broadcast received
RECEIVE_LISTEN_ONLY = 0x20
RECEIVE_BROADCAST = 0x40
SEND = 0x40  # + 0x01 read exception (01-03), 0x02 abort (04), 0x04 busy, 0x08 NAK, 0x20 listen-only
SEND_READ_EXCEPTION = 0x01
SEND_ABORT_EXCEPTION = 0x02
ENTERED_LISTEN_ONLY = 0x04
COMM_RESTART = 0x00

_RESTART = 0x0001
_LISTEN_ONLY = 0x0004


def _u16(value: int) -> int:
    return value & 0xFFFF


@dataclass(slots=True)
class Diagnostics:
    """The counters, the event log and the listen-only flag of the server's one "port"."""

    bus_messages: int = 0  # 0B: every ADU seen (protocol id 0), addressed to us or not
    bus_comm_errors: int = 0  # 0C: streams closed for an MBAP framing error (TCP's CRC error)
    exceptions: int = 0  # 0D: exception responses sent
    server_messages: int = 0  # 0E: requests addressed to us (station, 0 or 0xFF)
    no_responses: int = 0  # 0F: requests addressed to us and not answered (listen-only)
    naks: int = 0  # 10: never (no exception 07 over TCP)
    busy: int = 0  # 11: never (requests wait for END, none is refused busy)
    overruns: int = 0  # 12: never (TCP does not overrun characters)
    event_count: int = 0  # FC0B: requests completed without an exception (not 0B/0C)
    listen_only: bool = False
    ascii_delimiter: int = 0x0A  # FC08 sub 03 (kept; no ASCII framing over TCP)
    events: deque[int] = field(default_factory=lambda: deque(maxlen=EVENT_LOG_SIZE))

    def saw_bus_message(self) -> None:
        self.bus_messages = _u16(self.bus_messages + 1)

    def saw_framing_error(self) -> None:
        self.bus_comm_errors = _u16(self.bus_comm_errors + 1)

    def clear_counters(self) -> None:
        self.bus_messages = self.bus_comm_errors = self.exceptions = 0
        self.server_messages = self.no_responses = self.naks = self.busy = self.overruns = 0
        self.event_count = 0

    def counter(self, sub_function: int) -> int | None:
        """The counter FC08 sub-function 0B-12 returns (None for other sub-functions)."""
        return {
            0x0B: self.bus_messages,
            0x0C: self.bus_comm_errors,
            0x0D: self.exceptions,
            0x0E: self.server_messages,
            0x0F: self.no_responses,
            0x10: self.naks,
            0x11: self.busy,
            0x12: self.overruns,
        }.get(sub_function)

    def serve(self, pdu: bytes, unit: int, run: Callable[[bytes], bytes]) -> bytes | None:
        """Count, log and (unless listen-only) run one request addressed to us; the reply or
        None when none is sent."""
        self.server_messages = _u16(self.server_messages + 1)
        event = RECEIVE | (RECEIVE_BROADCAST if unit == 0 else 0)
        self.events.appendleft(event | (RECEIVE_LISTEN_ONLY if self.listen_only else 0))
        sub = (pdu[1] << 8) | pdu[2] if len(pdu) >= 3 and pdu[0] == 0x08 else None
        if self.listen_only:
            if sub == _RESTART and len(pdu) == 5 and pdu[3:5] in (b"\x00\x00", b"\xff\x00"):
                self._restart(clear_log=pdu[3] == 0xFF)
            else:
                self.no_responses = _u16(self.no_responses + 1)
            return None  # spec 6.8.1: no response in listen-only mode, not even to the restart
        if sub == _LISTEN_ONLY and pdu[3:] == b"\x00\x00":
            self.listen_only = True
            self.no_responses = _u16(self.no_responses + 1)
            self.events.appendleft(ENTERED_LISTEN_ONLY)
            return None  # spec 6.8.1 sub 04: no response is returned
        reply = run(pdu)
        if reply[0] & 0x80:
            self.exceptions = _u16(self.exceptions + 1)
            code = reply[1]
            bits = SEND_READ_EXCEPTION if code in (1, 2, 3) else SEND_ABORT_EXCEPTION
            self.events.appendleft(SEND | bits)
        else:
            if pdu[0] not in (0x0B, 0x0C):  # spec 6.9: not for the event counter fetches
                self.event_count = _u16(self.event_count + 1)
            self.events.appendleft(SEND)
        if sub == _RESTART and not reply[0] & 0x80:
            self._restart(clear_log=pdu[3] == 0xFF)
        return reply

    def _restart(self, *, clear_log: bool) -> None:
        """FC08 sub 01: counters cleared, listen-only left, the log cleared on FF00."""
        self.clear_counters()
        self.listen_only = False
        if clear_log:
            self.events.clear()
        self.events.appendleft(COMM_RESTART)
