"""The cell as services: `palletizer plc`, `drive`, `mechanics` and `health` as real processes on
loopback TCP, checked from outside with pyModbusTCP (a client we did not write).

The dead-drive test kills the y drive's process (SIGKILL) in the middle of a paced move and
checks what the cabinet would show: the y drive's INP and ALM inputs drop (ALM is normally
closed: OFF = alarm), RD of the series chain drops, the program raises its y drive alarm bit
(alarm_code bit 1, docs/register-map.md) and stops the axes; a fresh drive process, a reset
and a homing bring the cell back.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from protocols.contract import INDEX
from tests.helpers.services import (
    SEPARATE,
    Plc,
    cli,
    field_services,
    running_plc,
    start_service,
    stop,
)

X_Y_INP, X_Y_ALM, X_RD = 0o16, 0o22, 0o25  # the cell's wiring (docs/cell.md)
X_INPUTS_ADDRESS = 0x3400  # discrete inputs: X from 0x3400 (docs/modbus.md)
Y_DRIVE_ALARM_BIT = 1 << 1


def _wait(what: str, done: Callable[[], bool], timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not done():
        assert time.monotonic() < deadline, f"{what}: not within {timeout_s} s"
        time.sleep(0.02)


def _m(plc: Plc, name: str) -> bool:
    bits = plc.modbus.read_coils(INDEX[name], 1)
    assert bits is not None, plc.modbus.last_error_as_txt
    return bool(bits[0])


def _x(plc: Plc, index: int) -> bool:
    bits = plc.modbus.read_discrete_inputs(X_INPUTS_ADDRESS + index, 1)
    assert bits is not None, plc.modbus.last_error_as_txt
    return bool(bits[0])


def _d(plc: Plc, d: int, count: int = 1) -> list[int]:
    words = plc.modbus.read_holding_registers(d, count)
    assert words is not None, plc.modbus.last_error_as_txt
    return list(words)


def _command(plc: Plc, name: str) -> None:
    assert plc.modbus.write_single_coil(INDEX[name], True), plc.modbus.last_error_as_txt


def _s32_words(value: int) -> list[int]:
    v = value & 0xFFFFFFFF
    return [v & 0xFFFF, v >> 16]


def _positions(plc: Plc) -> list[int]:
    return _d(plc, INDEX["position_x"], 8)


def _home(plc: Plc) -> None:
    _command(plc, "cmd_home")
    _wait("homing", lambda: _m(plc, "st_homed") and not _m(plc, "st_homing"))


def test_a_drive_killed_mid_move_is_a_dead_drive_and_reset_and_homing_recover() -> None:
    with running_plc("--speed", "20") as plc, field_services(plc.link, SEPARATE) as procs:
        # the clock starts once all five have joined; Modbus is served at END of scan
        _wait("clock running", lambda: plc.modbus.read_coils(0, 1) is not None)
        _wait("servo ready", lambda: _m(plc, "st_servo_ready"))
        _home(plc)
        # a long y move (100,000 pulses at 10 kHz: 10 s of virtual time)
        words = [w for v in (0, 100_000, 0, 0) for w in _s32_words(v)]
        assert plc.modbus.write_multiple_registers(INDEX["target_x"], words)
        freqs = [w for v in (0, 10_000, 0, 0) for w in _s32_words(v)]
        assert plc.modbus.write_multiple_registers(INDEX["freq_x"], freqs)
        _command(plc, "cmd_move")
        _wait("moving", lambda: _m(plc, "st_moving"))
        time.sleep(0.2)
        assert _x(plc, X_Y_INP) is False or _x(plc, X_RD)  # still alive and moving
        procs[1].send_signal(signal.SIGKILL)  # the y drive: SEPARATE is x, y, z, w, mech
        procs[1].wait(timeout=10)
        _wait("drive alarm", lambda: _d(plc, INDEX["alarm_code"])[0] & Y_DRIVE_ALARM_BIT)
        assert _x(plc, X_Y_INP) is False
        assert _x(plc, X_Y_ALM) is False  # normally closed: OFF = alarm (power lost)
        assert _x(plc, X_RD) is False
        assert _m(plc, "st_alarm") and not _m(plc, "st_servo_ready")
        _wait("move ended", lambda: not _m(plc, "st_moving"))
        seen: list[list[int]] = [_positions(plc)]

        def settled() -> bool:  # the pulse output decelerates to a stop (program: 100 ms)
            time.sleep(0.3)  # up to 6 s of virtual time
            seen.append(_positions(plc))
            return seen[-1] == seen[-2]

        _wait("axes stopped", settled, timeout_s=30)
        y_pls = seen[-1][2] | seen[-1][3] << 16
        assert 0 < y_pls < 100_000  # stopped part way
        # the drive comes back: a fresh process (a power-on), then reset and homing
        procs[1] = start_service(("drive", "--axis", "y"), plc.link)
        _wait("servo ready again", lambda: _x(plc, X_RD) and _x(plc, X_Y_ALM))
        _command(plc, "cmd_reset")
        _wait("reset", lambda: not _m(plc, "st_alarm"))
        _home(plc)
        assert _d(plc, INDEX["alarm_code"])[0] == 0
        assert _m(plc, "st_homed")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _probe(port: int) -> str:
    r = subprocess.run(cli("health", "--port", str(port)), capture_output=True, text=True,
                       timeout=30, check=False)  # fmt: skip
    return r.stdout


def test_sigterm_stops_every_service_with_status_0_and_frees_its_ports() -> None:
    health = _free_port()
    with running_plc("--speed", "1", "--health-port", str(health)) as plc:
        probe = subprocess.run(
            cli("health", "--port", str(health)),
            capture_output=True,
            text=True,
            timeout=30,
            check=False,
        )
        assert probe.returncode == 1 and probe.stdout.startswith("starting plc")
        with field_services(plc.link, SEPARATE) as procs:
            _wait(
                "running",
                lambda: (
                    subprocess.run(
                        cli("health", "--port", str(health)),
                        capture_output=True,
                        timeout=30,
                        check=False,
                    ).returncode
                    == 0
                ),
            )
            for p in procs:
                code, _, err = stop(p)
                assert code == 0, err
        plc.proc.send_signal(signal.SIGINT)
        out, err = plc.proc.communicate(timeout=10)
        assert plc.proc.returncode == 0, err
        assert "palletizer plc: stopped after" in out
        for port in (plc.port, int(plc.link.rpartition(":")[2]), health):
            with socket.socket() as s:  # nothing listens any more
                assert s.connect_ex(("127.0.0.1", port)) != 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("drive",), "the following arguments are required: --axis"),
        (("drive", "--axis", "q"), "argument --axis: invalid choice: 'q'"),
        (("drive", "--axis", "x", "--link", "nowhere"), "--link 'nowhere': expected HOST:PORT"),
        (("mechanics", "--drives", "x,x"), "--drives 'x,x': expected distinct axes"),
        (("plc", "--speed", "fast"), "--speed 'fast': expected a factor"),
        (("plc", "--field", "v"), "'v': unknown device 'v'"),
        (("plc", "--dead-after-ms", "0"), "--dead-after-ms 0: must be ≥ 1"),
        (("plc", "--log-level", "loud"), "argument --log-level: invalid choice: 'loud'"),
        (("health",), "the following arguments are required: --port"),
    ],
)
def test_a_bad_flag_gets_one_clear_line_and_status_2(args: tuple[str, ...], message: str) -> None:
    r = subprocess.run(cli(*args), capture_output=True, text=True, timeout=30, check=False)
    assert r.returncode == 2
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith(f"palletizer {args[0]}: error:") and message in last


@pytest.mark.parametrize("service", ["plc", "drive", "mechanics", "health"])
def test_every_service_has_help(service: str) -> None:
    r = subprocess.run(
        cli(service, "--help"), capture_output=True, text=True, timeout=30, check=False
    )
    assert r.returncode == 0 and f"usage: palletizer {service}" in r.stdout


def test_a_drive_with_no_plc_to_join_says_so_in_one_line() -> None:
    port = _free_port()
    r = subprocess.run(
        cli("drive", "--axis", "x", "--link", f"127.0.0.1:{port}", "--connect-timeout-s", "0.3"),
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith("palletizer drive: error:")


def test_all_services_in_one_process_run_the_cell_over_a_unix_socket(tmp_path: Path) -> None:
    health = _free_port()
    sock = tmp_path / "field.sock"
    with running_plc("--field", "all", "--speed", "5", "--link", str(sock),
                     "--health-port", str(health)) as plc:  # fmt: skip
        _wait("clock running", lambda: plc.modbus.read_coils(0, 1) is not None)
        _wait("servo ready", lambda: _m(plc, "st_servo_ready"))
        probe = subprocess.run(cli("health", "--port", str(health)), capture_output=True,
                               text=True, timeout=30, check=False)  # fmt: skip
        assert probe.returncode == 0
        assert probe.stdout.startswith("ok plc") and "field=mechanics,w,x,y,z" in probe.stdout
        assert plc.link == str(sock)
        plc.proc.send_signal(signal.SIGTERM)
        plc.proc.communicate(timeout=10)
        assert plc.proc.returncode == 0
    assert not sock.exists()  # the socket file is removed on a clean stop


def test_the_plc_takes_the_emulators_access_options() -> None:
    """--read-only, --writable contract and --allow-from on `palletizer plc`, as a Modbus
    client sees them (exception codes from docs/modbus.md: 01 write refused, 02 not writable)."""
    with running_plc("--field", "all", "--speed", "max", "--read-only") as plc:
        _wait("clock running", lambda: plc.modbus.read_coils(0, 1) is not None)
        assert not plc.modbus.write_single_coil(INDEX["cmd_home"], True)
        assert plc.modbus.last_except == 1
    with running_plc("--field", "all", "--speed", "max", "--writable", "contract") as plc:
        _wait("clock running", lambda: plc.modbus.read_coils(0, 1) is not None)
        assert plc.modbus.write_multiple_registers(INDEX["target_x"], [1, 0])
        assert not plc.modbus.write_single_register(0, 1)  # D0: not in the contract
        assert plc.modbus.last_except == 2
    health = _free_port()
    with running_plc("--field", "all", "--speed", "max", "--allow-from", "10.0.0.0/8",
                     "--health-port", str(health)) as plc:  # fmt: skip
        _wait("clock running", lambda: _probe(health).startswith("ok plc"))
        assert plc.modbus.read_coils(0, 1) is None  # 127.0.0.1 is not admitted
        assert plc.proc.poll() is None


def test_the_plc_warns_once_when_it_listens_beyond_loopback_with_no_access_control() -> None:
    with running_plc("--host", "0.0.0.0") as plc:
        plc.proc.send_signal(signal.SIGTERM)
        _, err = plc.proc.communicate(timeout=10)
    warnings = [ln for ln in err.splitlines() if "warning" in ln]
    assert len(warnings) == 1 and "palletizer plc: warning: listening on 0.0.0.0" in warnings[0]
    with running_plc("--host", "0.0.0.0", "--allow-from", "127.0.0.0/8") as plc:
        plc.proc.send_signal(signal.SIGTERM)
        _, err = plc.proc.communicate(timeout=10)
    assert "warning" not in err


def test_a_lockstep_plc_whose_field_is_gone_still_stops_on_sigterm() -> None:
    with running_plc("--speed", "max") as plc:
        with field_services(plc.link, SEPARATE) as procs:
            _wait("scanning", lambda: len(_d(plc, 8340, 2)) == 2)
            for p in procs:
                p.kill()
                p.wait(10)
        _wait("every device dead", lambda: not _x(plc, X_RD))  # Modbus is still served
        plc.proc.send_signal(signal.SIGTERM)
        out, err = plc.proc.communicate(timeout=10)
        assert plc.proc.returncode == 0, err
        assert "palletizer plc: stopped after" in out
