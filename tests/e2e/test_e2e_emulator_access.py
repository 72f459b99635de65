"""`palletizer emulator` as a user runs it: SIGHUP stops it as SIGTERM does, the one-line warning
for a non-loopback listen address without access control, and the access flags seen by
pyModbusTCP (a client we did not write)."""

from __future__ import annotations

import contextlib
import signal
import subprocess
from collections.abc import Iterator

import pytest
from pyModbusTCP.client import ModbusClient

from tests.helpers.e2e import BANNER, START_TIMEOUT_S, STOP_TIMEOUT_S, palletizer, read_line


@contextlib.contextmanager
def emulator(*args: str) -> Iterator[tuple[subprocess.Popen[str], int]]:
    proc = subprocess.Popen(
        [palletizer(), "emulator", "--port", "0", "--speed", "max", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = read_line(proc.stdout, START_TIMEOUT_S)
        m = BANNER.search(line)
        if m is None:
            proc.kill()
            pytest.fail(f"emulator did not start: {line!r} {proc.communicate()[1]!r}")
        yield proc, int(m["port"])
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGTERM])
def test_sighup_stops_like_sigterm(sig: signal.Signals) -> None:
    with emulator() as (proc, _):
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=STOP_TIMEOUT_S)
    assert proc.returncode == 0, err
    assert "stopped after" in out and "Traceback" not in err


def stop(proc: subprocess.Popen[str]) -> str:
    proc.send_signal(signal.SIGTERM)
    return proc.communicate(timeout=STOP_TIMEOUT_S)[1]


def test_open_listen_address_without_access_control_warns_once() -> None:
    with emulator("--host", "0.0.0.0") as (proc, _):
        err = stop(proc)
    warnings = [ln for ln in err.splitlines() if "warning" in ln]
    assert len(warnings) == 1 and "0.0.0.0 with no access control" in warnings[0], err
    with emulator("--host", "0.0.0.0", "--allow-from", "127.0.0.0/8") as (proc, _):
        assert "warning" not in stop(proc)
    with emulator() as (proc, _):  # loopback: no warning
        assert "warning" not in stop(proc)


def test_writable_contract_through_the_cli() -> None:
    with emulator("--writable", "contract") as (proc, port):
        client = ModbusClient(host="127.0.0.1", port=port, timeout=3.0)
        assert client.write_multiple_registers(100, [1, 0])  # D100-D101: target_x
        assert not client.write_single_register(0, 1)  # D0: not in the contract
        assert client.last_except == 2
        assert not client.write_single_coil(20, True)  # M20 st_homed: status
        assert client.last_except == 2
        assert client.read_holding_registers(0, 1) is not None
        client.close()
        stop(proc)


def test_read_only_through_the_cli() -> None:
    with emulator("--read-only") as (proc, port):
        client = ModbusClient(host="127.0.0.1", port=port, timeout=3.0)
        assert not client.write_single_coil(10, True)
        assert client.last_except == 1
        assert client.read_coils(10, 1) == [False]
        client.close()
        stop(proc)
