"""End-to-end helpers: the installed `palletizer` script in real subprocesses, real loopback TCP.

`running_emulator()` starts `palletizer emulator --port 0` (the OS picks a free port, so tests
never race for one) and reads the bound port from its "Modbus TCP on H:P" line; `hmi(...)`
runs `palletizer hmi --port P ...` to completion; `ModbusProbe` reads and writes the PLC
with pyModbusTCP, a client we did not write, at the addresses of docs/modbus.md.
"""

from __future__ import annotations

import contextlib
import os
import re
import select
import shutil
import signal
import subprocess
import time
import weakref
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import IO

import pytest
from pyModbusTCP.client import ModbusClient
from pyModbusTCP.utils import get_2comp, word_list_to_long

PALLETIZER = shutil.which("palletizer")
START_TIMEOUT_S = 60.0  # hang guards only (a broken build fails instead of hanging)
STOP_TIMEOUT_S = 10.0
BANNER = re.compile(r"Modbus TCP on (?P<host>[\d.]+):(?P<port>\d+), speed (?P<speed>\S+)")

# docs/modbus.md: D0-D7999 at 0x0000, D8000-D8511 at 0x1F40; 32-bit values low word first.
D8000_ADDRESS = 0x1F40


def palletizer() -> str:
    if PALLETIZER is None:
        pytest.fail("the `palletizer` script is not installed (pip install -e .)")
    return PALLETIZER


# per pipe: bytes read past the last line handed out (weak: a closed pipe's fd is reused)
_PENDING: weakref.WeakKeyDictionary[IO[str], bytes] = weakref.WeakKeyDictionary()


def read_line(stream: IO[str] | None, timeout_s: float) -> str:
    """One line from a subprocess pipe, or "" if none arrives in time / at EOF.

    Reads the pipe's fd directly: a `readline()` on the text wrapper after `select` would pull
    two lines that arrived together into the wrapper's buffer, where `select` cannot see the
    second (a restore notice and the banner printed back to back then looked like a hang)."""
    assert stream is not None
    fd = stream.fileno()
    deadline = time.monotonic() + timeout_s
    data = _PENDING.pop(stream, b"")
    while b"\n" not in data:
        ready, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
        chunk = os.read(fd, 65536) if ready else b""
        if not chunk:
            _PENDING[stream] = data
            return ""
        data += chunk
    line, rest = data.split(b"\n", 1)
    _PENDING[stream] = rest
    return line.decode("utf-8", "replace") + "\n"


def unread(stream: IO[str] | None) -> str:
    """What `read_line` read past its last line (call before `communicate()`)."""
    assert stream is not None
    return _PENDING.pop(stream, b"").decode("utf-8", "replace")


@dataclass
class Emulator:
    proc: subprocess.Popen[str]
    banner: str
    host: str
    port: int
    preamble: list[str] = field(default_factory=list)

    def stop(self, sig: int = signal.SIGINT) -> tuple[int, str, str]:
        """Send `sig` and wait; returns (exit code, rest of stdout, stderr)."""
        self.proc.send_signal(sig)
        early = unread(self.proc.stdout)
        out, err = self.proc.communicate(timeout=STOP_TIMEOUT_S)
        return self.proc.returncode, early + out, err


@contextlib.contextmanager
def running_emulator(
    *extra: str, speed: str = "max", port: int = 0, kill_at_exit: bool = False
) -> Iterator[Emulator]:
    """`palletizer emulator --port P --speed S EXTRA...`, up to its banner line (lines before
    it, such as a state restore's, are kept in `Emulator.preamble`)."""
    proc = subprocess.Popen(
        [palletizer(), "emulator", "--port", str(port), "--speed", speed, *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        preamble: list[str] = []
        line = read_line(proc.stdout, START_TIMEOUT_S)
        while line and BANNER.search(line) is None and len(preamble) < 5:
            preamble.append(line)
            line = read_line(proc.stdout, START_TIMEOUT_S)
        m = BANNER.search(line)
        if m is None:
            proc.kill()
            _, err = proc.communicate(timeout=STOP_TIMEOUT_S)
            pytest.fail(f"emulator did not start: stdout {line!r}, stderr {err!r}")
        yield Emulator(proc, line, m["host"], int(m["port"]), preamble)
    finally:
        if proc.poll() is None and kill_at_exit:
            proc.kill()
            proc.communicate()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.communicate(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()


def hmi(port: int, *args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [palletizer(), "hmi", "--port", str(port), *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


def run(*args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess[str]:
    """`palletizer ARGS...` to completion."""
    return subprocess.run(
        [palletizer(), *args], capture_output=True, text=True, timeout=timeout_s, check=False
    )


class ModbusProbe:
    """pyModbusTCP on the emulator: D registers (D8000 up mapped at 0x1F40) and M coils."""

    def __init__(self, emulator: Emulator) -> None:
        self.client = ModbusClient(host=emulator.host, port=emulator.port, timeout=3.0)

    def close(self) -> None:
        self.client.close()

    def __enter__(self) -> ModbusProbe:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @staticmethod
    def _address(d: int) -> int:
        return d if d < 8000 else D8000_ADDRESS + (d - 8000)

    def words(self, d: int, count: int) -> list[int]:
        words = self.client.read_holding_registers(self._address(d), count)
        assert words is not None, self.client.last_error_as_txt
        return list(words)

    def s32(self, d: int) -> int:
        return int(get_2comp(word_list_to_long(self.words(d, 2), big_endian=False)[0], 32))

    def set_coil(self, m: int, value: bool) -> None:
        assert self.client.write_single_coil(m, value), self.client.last_error_as_txt
