"""One controller at a time (issue 13 item 8), in real subprocesses over real loopback TCP:
a second `hmi run` or `hmi home` while a job runs is refused with one line naming the owner
and the job finishes; a raw Modbus command bit from another client is refused with D30 bit 15
and stops nothing; `--take-over` takes the lease, and the job that lost it says so in one
line; `status` tells a finished job from an interrupted one (job_active, M500 / M29).

Devices and bits from docs/register-map.md.
"""

from __future__ import annotations

import subprocess
import time

from tests.helpers.e2e import ModbusProbe, hmi, palletizer, running_emulator

ST_HOMING_M = 21
ST_MOVING_M = 22
CMD_HOME_M = 10
ALARM_D = 30
LEASE_OWNER_D = 50
BIT_LEASE = 1 << 15


def _start_run(port: int, boxes: int) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [palletizer(), "hmi", "run", "--boxes", str(boxes), "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _wait_moving(probe: ModbusProbe, proc: subprocess.Popen[str]) -> int:
    """Until the job moves; returns the lease owner the PLC shows then."""
    deadline = time.monotonic() + 60
    while not probe.client.read_coils(ST_MOVING_M, 1)[0]:
        assert time.monotonic() < deadline and proc.poll() is None
    return probe.words(LEASE_OWNER_D, 1)[0]


def test_a_second_run_and_a_second_home_are_refused_and_the_first_job_finishes() -> None:
    with running_emulator(speed="1") as emu:
        assert hmi(emu.port, "home").returncode == 0
        first = _start_run(emu.port, boxes=1)
        with ModbusProbe(emu) as probe:
            owner = _wait_moving(probe, first)
            assert owner == first.pid or first.pid > 0xFFFF  # an HMI's id is its pid
            for op in (("run", "--boxes", "1"), ("home",)):
                second = hmi(emu.port, *op)
                assert second.returncode == 1
                lines = second.stderr.strip().splitlines()
                assert len(lines) == 1 and "Traceback" not in second.stderr
                assert f"owner {owner}" in lines[0] and "--take-over" in lines[0]
            status = hmi(emu.port, "status", "--boxes", "1")
            assert f"job: running, controlled by {owner}" in status.stdout
            probe.set_coil(CMD_HOME_M, True)  # a raw client's home, mid-job
            # bit 15 stands from the next scan until the owner's next move is accepted (which
            # clears the refusals): read until it is seen (a fixed sleep raced that, in CI)
            alarm, deadline = 0, time.monotonic() + 5
            while not alarm & BIT_LEASE and time.monotonic() < deadline:
                alarm = probe.words(ALARM_D, 1)[0]
            assert alarm == BIT_LEASE
            assert not probe.client.read_coils(ST_HOMING_M, 1)[0]  # the home was not taken
            out, err = first.communicate(timeout=120)
        assert first.returncode == 0, err
        assert "job done: 1 of 1 boxes placed" in out
        status = hmi(emu.port, "status", "--boxes", "1")
        assert "job: none active; the last job ended with 1 boxes placed" in status.stdout
        assert "lease: free" in status.stdout


def test_take_over_takes_the_lease_and_the_job_that_lost_it_says_so() -> None:
    with running_emulator(speed="1") as emu:
        assert hmi(emu.port, "home").returncode == 0
        first = _start_run(emu.port, boxes=2)
        with ModbusProbe(emu) as probe:
            _wait_moving(probe, first)
            taken = hmi(emu.port, "reset", "--take-over")
            assert taken.returncode == 0, taken.stderr
            _out, err = first.communicate(timeout=60)
        assert first.returncode == 1
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "another controller took over the PLC's lease" in lines[0]
        status = hmi(emu.port, "status", "--boxes", "2")
        assert "job interrupted" in status.stdout or "job: interrupted" in status.stdout
