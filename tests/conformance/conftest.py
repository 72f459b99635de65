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
from collections.abc import Iterator

import pytest

from tests.helpers.modbus_client import Client, Target
from tests.helpers.server_thread import ServerThread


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


@pytest.fixture
def client(target: Target) -> Iterator[Client]:
    c = Client(target)
    yield c
    c.close()
