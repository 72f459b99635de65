"""Target of the conformance suite: MODBUS_TARGET=host:port (any Modbus TCP server), else our
own server started on a free loopback port.

Knobs for a foreign server: MODBUS_UNIT (its unit id, default 1), MODBUS_BAD_REGISTER and
MODBUS_BAD_COIL (an address it does not map; defaults are gaps in the FX3U map), MODBUS_OURS=1
to also run the cases that check our documented choices (unit-id policy, connection close).
The cases write holding registers and coils 0x0000-0x01FF: the target must map them, writable,
and nothing else may write them while the suite runs.
"""

from __future__ import annotations

import os
import socket
import struct
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from tests.helpers.server_thread import ServerThread


@dataclass(frozen=True)
class Target:
    host: str
    port: int
    unit: int
    bad_register: int  # a holding-register address the server does not map
    bad_coil: int  # a coil address the server does not map
    ours: bool  # our server: check our documented policies too


@pytest.fixture(scope="session")
def target() -> Iterator[Target]:
    env = os.environ.get("MODBUS_TARGET")
    bad_register = int(os.environ.get("MODBUS_BAD_REGISTER", "0xB000"), 0)
    bad_coil = int(os.environ.get("MODBUS_BAD_COIL", "0x3400"), 0)
    unit = int(os.environ.get("MODBUS_UNIT", "1"), 0)
    if env:
        host, _, port_text = env.rpartition(":")
        ours = os.environ.get("MODBUS_OURS") == "1"
        yield Target(host, int(port_text), unit, bad_register, bad_coil, ours)
        return
    with ServerThread() as server:
        host, port = server.address
        yield Target(host, port, unit, bad_register, bad_coil, True)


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


@pytest.fixture
def client(target: Target) -> Iterator[Client]:
    c = Client(target)
    yield c
    c.close()
