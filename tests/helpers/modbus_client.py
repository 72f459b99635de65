"""A raw-socket Modbus TCP client and the description of a server under test, shared by the
conformance suite (tests/conformance/) and any test that speaks bytes to a server."""

from __future__ import annotations

import socket
import struct
from dataclasses import dataclass


@dataclass(frozen=True)
class Target:
    host: str
    port: int
    unit: int
    bad_register: int  # a holding-register address the server does not map
    bad_coil: int  # a coil address the server does not map
    ours: bool  # our server: check our documented policies too


class Client:
    """A raw Modbus TCP connection: bytes out, whole ADUs in."""

    def __init__(self, target: Target, timeout_s: float = 3.0) -> None:
        self.target = target
        self.sock = socket.create_connection((target.host, target.port), timeout=timeout_s)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def adu(self, tid: int, pdu: bytes, *, unit: int | None = None, pid: int = 0) -> bytes:
        u = self.target.unit if unit is None else unit
        return struct.pack(">HHHB", tid, pid, len(pdu) + 1, u) + pdu

    def send(self, data: bytes) -> None:
        self.sock.sendall(data)

    def recv_exact(self, n: int) -> bytes:
        out = b""
        while len(out) < n:
            chunk = self.sock.recv(n - len(out))
            if not chunk:
                raise ConnectionError(f"server closed the connection after {out.hex()}")
            out += chunk
        return out

    def recv_adu(self) -> bytes:
        """One whole response ADU (header and PDU) as raw bytes."""
        header = self.recv_exact(7)
        (length,) = struct.unpack(">H", header[4:6])
        return header + self.recv_exact(length - 1)

    def request(self, tid: int, pdu: bytes, *, unit: int | None = None) -> bytes:
        self.send(self.adu(tid, pdu, unit=unit))
        return self.recv_adu()

    def silent_for(self, seconds: float) -> bool:
        """True if nothing arrives for `seconds` (or the server closed the connection)."""
        self.sock.settimeout(seconds)
        try:
            data = self.sock.recv(1)
        except TimeoutError:
            return True
        finally:
            self.sock.settimeout(3.0)
        return data == b""

    def closed_by_server(self, within_s: float) -> bool:
        self.sock.settimeout(within_s)
        try:
            return self.sock.recv(1) == b""
        except TimeoutError:
            return False
        except ConnectionResetError:
            return True

    def close(self) -> None:
        self.sock.close()
