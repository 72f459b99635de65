"""`palletizer emulator --mqtt` and `palletizer fault` as a user runs them: real processes, a
real mosquitto on loopback, mosquitto_sub as the observer. The birth and the last will, a
clean stop, faults from the command line, and a broker outage in the middle of a job.
"""

from __future__ import annotations

import contextlib
import re
import signal
import subprocess
import time
from collections.abc import Callable, Iterator

import pytest

from tests.helpers.e2e import BANNER, STOP_TIMEOUT_S, Emulator, hmi, palletizer, read_line, run
from tests.helpers.mosquitto import Broker, Message, broker, subscriber

CELL = "e2e"
PREFIX = f"palletizer/{CELL}"
STATS = re.compile(r"MQTT telemetry: (\d+) published, (\d+) dropped, (\d+) connections")


@contextlib.contextmanager
def emulator(b: Broker, *extra: str, speed: str = "max") -> Iterator[Emulator]:
    proc = subprocess.Popen(
        [palletizer(), "emulator", "--port", "0", "--speed", speed, "--mqtt", b.address,
         "--cell", CELL, *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        line = read_line(proc.stdout, 20.0)
        m = BANNER.search(line)
        if m is None:
            proc.kill()
            pytest.fail(f"emulator did not start: {line!r} {proc.communicate()[1]!r}")
        yield Emulator(proc, line, m["host"], int(m["port"]))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def fault(b: Broker, *args: str, cell: str = CELL) -> subprocess.CompletedProcess[str]:
    return run("fault", "--broker", b.address, "--cell", cell, "--timeout", "3", *args)


def test_birth_clean_stop_and_last_will() -> None:
    service = f"{PREFIX}/service/emulator"

    def online(state: bool) -> Callable[[Message], bool]:
        return lambda m: m.topic == service and m.payload["online"] is state

    with broker() as b, subscriber(b, f"{PREFIX}/#") as sub:
        with emulator(b) as emu:
            sub.wait_for(online(True))
            sub.wait_for(lambda m: m.topic == f"{PREFIX}/plc/status")
            code, out, _ = emu.stop(signal.SIGTERM)
            assert code == 0
            published, dropped, connects = map(int, STATS.search(out).groups())  # type: ignore[union-attr]
            assert published > 0 and dropped == 0 and connects == 1
            sub.wait_for(online(False))  # said so itself before leaving
        n = len(sub.received)
        with emulator(b) as emu:
            sub.wait_for(online(True), after=n)
            emu.proc.kill()  # SIGKILL: no goodbye; the broker publishes the will
            emu.proc.communicate(timeout=STOP_TIMEOUT_S)
            will = sub.wait_for(online(False), after=n)
            assert will.payload == {"online": False, "service": "emulator",
                                    "faults_allowed": False}  # fmt: skip


def test_faults_from_the_command_line_show_on_modbus() -> None:
    with broker() as b:
        with emulator(b, "--allow-faults") as emu:
            done = fault(b, "estop", "press")
            assert done.returncode == 0, done.stderr
            assert done.stdout == "fault/estop: emergency stop pressed\n"
            deadline = time.monotonic() + 10.0  # hang guard
            while "emergency stop" not in (st := hmi(emu.port, "status")).stdout:
                assert time.monotonic() < deadline, st.stdout
            nobody = fault(b, "power", "off", cell="nosuchcell")
            assert nobody.returncode == 2
            assert "no answer on palletizer/nosuchcell/reply/fault/power" in nobody.stderr
        with emulator(b) as emu:
            refused = fault(b, "drive", "x", "block")
            assert refused.returncode == 1
            assert refused.stderr.strip().endswith(
                "refused: faults are off (start the service with --allow-faults)"
            )
            assert len(refused.stderr.strip().splitlines()) == 1


def test_a_broker_outage_mid_job_costs_only_telemetry() -> None:
    with broker() as b, emulator(b, speed="20") as emu:
        assert hmi(emu.port, "home").returncode == 0
        job = subprocess.Popen(
            [palletizer(), "hmi", "--port", str(emu.port), "run", "--boxes", "2"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        with subscriber(b, f"{PREFIX}/plc/status") as sub:
            sub.wait_for(lambda m: m.payload["moving"], timeout_s=30)
        b.stop()  # the broker goes away mid-move
        time.sleep(1.0)  # an outage of one wall second (20 s of cell time)
        assert job.poll() is None  # the job goes on without it
        b.start()
        out, err = job.communicate(timeout=120)
        assert job.returncode == 0, err
        assert "job done: 2 of 2 boxes placed" in out
        with subscriber(b, f"{PREFIX}/telemetry/emulator") as sub:
            stats = sub.wait_for(lambda m: m.payload["connects"] == 2, timeout_s=30).payload
        assert stats["dropped"] > 0
        code, tail, _ = emu.stop(signal.SIGINT)
        assert code == 0
        published, dropped, connects = map(int, STATS.search(tail).groups())  # type: ignore[union-attr]
        assert (dropped, connects) == (stats["dropped"], 2)
        print(f"broker outage: {dropped} messages dropped, {published} published")
