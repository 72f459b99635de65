"""Clients we did not write, against our server on a free loopback port.

mbpoll (Debian package, 0-based references with -0) and pyModbusTCP. Expected values are set
directly in device memory (or read back from it) through DeviceMemory's accessors.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Iterator

import pytest
from pyModbusTCP.client import ModbusClient
from pyModbusTCP.utils import get_2comp, long_list_to_word, word_list_to_long

from tests.helpers.server_thread import ServerThread

MBPOLL = shutil.which("mbpoll")
CURRENT_VALUE_Y0 = 0x1F40 + 340  # D8340/D8341: Y000 current value register (docs/modbus.md)
TARGET_X = 100  # D100/D101: x target pulses (the paper's DDRVA D100 D200 Y000 M100)


@pytest.fixture(scope="module")
def server() -> Iterator[ServerThread]:
    with ServerThread() as srv:
        yield srv


def mbpoll(server: ServerThread, options: list[str], values: tuple[str, ...] = ()) -> str:
    assert MBPOLL is not None
    host, port = server.address
    base = [MBPOLL, "-m", "tcp", "-p", str(port), "-a", "1", "-0", "-1", "-o", "2"]
    done = subprocess.run(
        [*base, *options, host, *values], capture_output=True, text=True, timeout=15, check=False
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def mbpoll_values(output: str) -> dict[int, str]:
    return {int(m[1]): m[2] for m in re.finditer(r"^\[(\d+)\]:\s+(\S+)", output, re.M)}


# Skipped only outside CI: under CI (CI=true, set by the runner) a missing mbpoll must fail.
needs_mbpoll = pytest.mark.skipif(
    MBPOLL is None and not os.environ.get("CI"), reason="Debian package mbpoll not installed"
)


@needs_mbpoll
def test_mbpoll_reads_d_registers(server: ServerThread) -> None:
    mem = server.core.memory
    mem.set_word("D", 200, 1234)
    mem.set_word("D", 201, 0xFFFF)
    mem.set_word("D", 202, 7)
    out = mbpoll(server, ["-t", "4", "-r", "200", "-c", "3"])
    assert mbpoll_values(out) == {200: "1234", 201: "65535", 202: "7"}


@needs_mbpoll
def test_mbpoll_reads_a_32_bit_current_value(server: ServerThread) -> None:
    server.core.memory.set_s32("D", 8340, -123456)
    # mbpoll's default word order for 32-bit types is low word first, as the FX3U's.
    out = mbpoll(server, ["-t", "4:int", "-r", str(CURRENT_VALUE_Y0), "-c", "1"])
    assert mbpoll_values(out) == {CURRENT_VALUE_Y0: "-123456"}


@needs_mbpoll
def test_mbpoll_writes_a_coil(server: ServerThread) -> None:
    mem = server.core.memory
    mem.set_bit("Y", 0o10, False)
    out = mbpoll(server, ["-t", "0", "-r", str(0x3308)], ("1",))  # Y010
    assert "Written 1 references" in out
    assert mem.get_bit("Y", 0o10) is True
    assert mem.get_bit("Y", 0o7) is False and mem.get_bit("Y", 0o11) is False


def test_pymodbustcp_reads_current_values_and_writes_a_target(server: ServerThread) -> None:
    mem = server.core.memory
    mem.set_s32("D", 8340, -250_000)  # Y000
    mem.set_s32("D", 8350, 99_999)  # Y001 (+10, FX3U special registers)
    client = ModbusClient(host=server.address[0], port=server.address[1], timeout=2.0)
    try:
        words = client.read_holding_registers(CURRENT_VALUE_Y0, 12)
        assert words is not None, client.last_error_as_txt
        longs = word_list_to_long(words, big_endian=False)  # low word first
        assert get_2comp(longs[0], 32) == -250_000
        assert get_2comp(longs[5], 32) == 99_999
        target = long_list_to_word([-300_000 & 0xFFFFFFFF], big_endian=False)
        assert client.write_multiple_registers(TARGET_X, target), client.last_error_as_txt
        assert mem.get_s32("D", TARGET_X) == -300_000
    finally:
        client.close()
