"""The HMI CLI against a real emulator process when things go wrong, and teach after a move.

A problem prints one clear line and exits 1; nothing is retried. Alarm meanings are the
register contract's D30 bits (docs/register-map.md): bit 5 "move refused: not homed".
"""

from __future__ import annotations

import signal
import subprocess
import time

from tests.helpers.e2e import ModbusProbe, hmi, palletizer, read_line, running_emulator

CMD_MOVE_M = 11  # M11 (docs/register-map.md)
ALARM_CODE_D = 30  # D30
NOT_HOMED_BIT = 1 << 5
# Y000, Y001, Y002 (docs/hardware.md#fx3u-positioning)
CURRENT_VALUE_D = {"x": 8340, "z": 8350, "y": 8360}
W_CURRENT_D = 116  # D116-D117: the 1PG's current address, copied by the program


def one_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    return lines[0]


def test_move_before_homing_is_refused_status_shows_it_and_reset_clears_it() -> None:
    with running_emulator() as emu:
        move = hmi(emu.port, "move", "1000", "2000", "3000")
        assert move.returncode == 1
        line = one_line(move.stderr)
        assert line.startswith("palletizer hmi move: ") and "not homed" in line
        assert move.stdout == ""

        with ModbusProbe(emu) as probe:
            assert probe.words(ALARM_CODE_D, 1) == [0]  # the HMI sent nothing
            probe.set_coil(CMD_MOVE_M, True)  # a move command the PLC must refuse itself
            deadline = time.monotonic() + 10.0  # hang guard
            while probe.words(ALARM_CODE_D, 1) == [0] and time.monotonic() < deadline:
                time.sleep(0.01)
            assert probe.words(ALARM_CODE_D, 1) == [NOT_HOMED_BIT]

        status = hmi(emu.port, "status")
        assert status.returncode == 0, status.stderr
        assert "alarms: move refused: not homed" in status.stdout.splitlines()
        assert "st_alarm" in status.stdout

        reset = hmi(emu.port, "reset")
        assert reset.returncode == 0, reset.stderr
        assert reset.stdout.strip() == "reset; alarms: none"

        after = hmi(emu.port, "status")
        assert "alarms: none" in after.stdout.splitlines()
        assert "st_alarm" not in after.stdout


def test_teach_prints_the_plcs_current_values_after_a_move() -> None:
    with running_emulator() as emu:
        assert hmi(emu.port, "home").returncode == 0
        # w omitted: it follows y, w = −(30/50)·y (cell.toml reducers) = −600.6 → −601
        # (nearest pulse; truncating toward zero would send −600)
        move = hmi(emu.port, "move", "2000", "1001", "-3000")
        assert move.returncode == 0, move.stderr
        assert move.stdout.strip() == "arrived at (2000, 1001, -3000, -601)"

        teach = hmi(emu.port, "teach")
        assert teach.returncode == 0, teach.stderr
        lines = teach.stdout.splitlines()
        with ModbusProbe(emu) as probe:
            plc = {axis: probe.s32(d) for axis, d in CURRENT_VALUE_D.items()}
            w = probe.s32(W_CURRENT_D)
        assert plc == {"x": 2000, "y": 1001, "z": -3000} and w == -601
        assert [ln for ln in lines if not ln.startswith("#")] == [
            f"x_pls = {plc['x']}",
            f"y_pls = {plc['y']}",
            f"z_pls = {plc['z']}",
        ]
        assert f"w = {w} follows y" in lines[0]


def test_emulator_killed_mid_job_the_hmi_exits_1_naming_host_and_port() -> None:
    with running_emulator() as emu:
        assert hmi(emu.port, "home").returncode == 0
        job = subprocess.Popen(
            [palletizer(), "hmi", "--port", str(emu.port), "--timeout", "1", "run"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            first = read_line(job.stderr, 60.0)  # the progress line of box 1
            assert "1/27 boxes" in first, first
            emu.proc.send_signal(signal.SIGKILL)  # the PLC vanishes mid-job
            out, err = job.communicate(timeout=30)  # bounded by the 1 s request time-out
        finally:
            if job.poll() is None:
                job.kill()
                job.communicate()
    assert job.returncode == 1
    assert "job done" not in out
    lines = [ln for ln in err.splitlines() if "boxes" not in ln]
    assert len(lines) == 1, err  # one line: no traceback, no pymodbus frame dump
    assert lines[0].startswith("palletizer hmi run: ")
    assert f"127.0.0.1:{emu.port}" in lines[0]

    gone = hmi(emu.port, "status")  # nothing listens any more
    assert gone.returncode == 1
    assert one_line(gone.stderr) == (
        f"palletizer hmi status: cannot connect to the PLC at 127.0.0.1:{emu.port}"
    )
