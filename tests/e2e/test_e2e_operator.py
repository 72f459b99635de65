"""The HMI as an operator meets it, in real subprocesses over real loopback TCP: Ctrl-C on a
running job stops the robot (one line, exit 130, no traceback); a unit id the emulator does
not answer says so; the connection options work after the operation."""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Callable

from tests.helpers.e2e import ModbusProbe, hmi, palletizer, running_emulator

ST_HOMING_M = 21  # docs/register-map.md
ST_MOVING_M = 22
ST_GRIPPED_M = 25
POSITION_X_D = 110
BOXES_PLACED_D = 500


def test_ctrl_c_on_run_stops_the_axes_and_exits_130() -> None:
    with running_emulator(speed="max") as emu:
        assert hmi(emu.port, "home").returncode == 0
        proc = subprocess.Popen(
            [palletizer(), "hmi", "run", "--boxes", "2", "--port", str(emu.port)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        with ModbusProbe(emu) as probe:
            deadline = time.monotonic() + 60
            while not probe.client.read_coils(ST_GRIPPED_M, 1)[0]:  # a box in the gripper
                assert time.monotonic() < deadline and proc.poll() is None
            proc.send_signal(signal.SIGINT)
            _out, err = proc.communicate(timeout=30)
            assert proc.returncode == 130, err
            assert "Traceback" not in err
            lines = [ln for ln in err.splitlines() if "interrupted" in ln]
            assert len(lines) == 1 and "stop command sent, axes stopped" in lines[0]
            assert not probe.client.read_coils(ST_MOVING_M, 1)[0]
            x = probe.s32(POSITION_X_D)
            time.sleep(0.2)
            assert probe.s32(POSITION_X_D) == x  # standing
        status = hmi(emu.port, "status", "--boxes", "2")
        assert status.returncode == 0
        assert "job interrupted" in status.stdout and "holding box 1" in status.stdout


def test_sigkill_mid_box_then_resume_places_every_box_once() -> None:
    with running_emulator(speed="max") as emu:
        assert hmi(emu.port, "home").returncode == 0
        proc = subprocess.Popen(
            [palletizer(), "hmi", "--port", str(emu.port), "run", "--boxes", "2"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        with ModbusProbe(emu) as probe:
            deadline = time.monotonic() + 90

            def wait_until(done: Callable[[], bool]) -> None:
                while not done():
                    assert time.monotonic() < deadline and proc.poll() is None

            def gripped() -> bool:
                return bool(probe.client.read_coils(ST_GRIPPED_M, 1)[0])

            # box 1 down (the sensor opens a little after D500 counts), then box 2 picked up
            wait_until(lambda: probe.words(BOXES_PLACED_D, 1)[0] >= 1 and not gripped())
            wait_until(gripped)
            proc.kill()
            proc.communicate(timeout=10)
            resumed = hmi(emu.port, "run", "--boxes", "2", "--resume")
            assert resumed.returncode == 0, resumed.stderr
            assert "holding box 2" in resumed.stdout
            assert "job done: 2 of 2 boxes placed" in resumed.stdout
            assert probe.words(BOXES_PLACED_D, 1)[0] == 2  # the PLC counted each box once


def test_a_unit_the_emulator_does_not_answer_says_so() -> None:
    with running_emulator() as emu:
        done = hmi(emu.port, "status", "--unit", "2", "--timeout", "0.5")
    assert done.returncode == 1
    assert f"no answer from unit 2 at 127.0.0.1:{emu.port} within 0.5 s" in done.stderr
    assert "answers units 0, 1 and 255" in done.stderr
    assert "lost" not in done.stderr


def test_connection_options_after_the_operation() -> None:
    with running_emulator() as emu:
        done = subprocess.run(
            [palletizer(), "hmi", "status", "--port", str(emu.port)],
            capture_output=True, text=True, timeout=30, check=False,
        )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("state: NOT HOMED")
    assert "UNREFERENCED" in done.stdout


def test_sighup_on_home_stops_homing_as_sigterm_does() -> None:
    with running_emulator(speed="1") as emu:  # real time: homing takes about 17 s
        proc = subprocess.Popen(
            [palletizer(), "hmi", "home", "--port", str(emu.port)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        with ModbusProbe(emu) as probe:
            deadline = time.monotonic() + 30
            while not probe.client.read_coils(ST_HOMING_M, 1)[0]:
                assert time.monotonic() < deadline and proc.poll() is None
            proc.send_signal(signal.SIGHUP)
            _out, err = proc.communicate(timeout=30)
            assert proc.returncode == 128 + signal.SIGTERM, err
            assert "Traceback" not in err
            assert "interrupted (SIGHUP): stop command sent, axes stopped" in err
            assert not probe.client.read_coils(ST_HOMING_M, 1)[0]
