"""`palletizer emulator --state-dir`: the latched devices survive SIGKILL, never torn.

A client writes an increasing 32-bit counter twice into latched registers with one FC16
request (D300-D301 and its mirror D302-D303, low word first) and records when each write was
acknowledged; the emulator is killed with SIGKILL at a random moment and started again on the
same folder. What it restored must be a value that was written, in both pairs (one snapshot,
never a mix), and not older than what was acknowledged `interval + slack` before the kill (the
file is rewritten every interval; the slack covers one write's fsync on a loaded machine).
The suite kills 4 times; `STATE_SOAK_KILLS=100` runs the soak.
"""

from __future__ import annotations

import os
import random
import signal
import time
from pathlib import Path

from tests.helpers.e2e import ModbusProbe, running_emulator

INTERVAL_MS = 50
SLACK_S = 1.0  # one snapshot + fsync on a shared, loaded machine; not a timing assertion
KILLS = int(os.environ.get("STATE_SOAK_KILLS", "4"))  # the soak: STATE_SOAK_KILLS=100


def _write_for(probe: ModbusProbe, start: int, seconds: float) -> list[tuple[float, int]]:
    acked: list[tuple[float, int]] = []
    n = start
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        n += 1
        words = [n & 0xFFFF, n >> 16] * 2
        assert probe.client.write_multiple_registers(300, words), probe.client.last_error_as_txt
        acked.append((time.monotonic(), n))
    return acked


def test_latched_devices_survive_sigkill_at_random_moments(tmp_path: Path) -> None:
    rng = random.Random(20261215)
    args = ("--state-dir", str(tmp_path), "--state-interval-ms", str(INTERVAL_MS))
    written: set[int] = {0}
    last = floor = 0
    for kill in range(KILLS):
        with running_emulator(*args, kill_at_exit=True) as emu, ModbusProbe(emu) as probe:
            w = probe.words(300, 4)
            value, mirror = w[0] | w[1] << 16, w[2] | w[3] << 16
            if kill > 0:
                assert any("restored" in line for line in emu.preamble), emu.preamble
            assert value == mirror, f"torn: {value} and {mirror} after kill {kill}"
            assert value in written, f"{value} was never written"
            assert value >= floor, f"kill {kill}: restored {value}, older than {floor}"
            acked = _write_for(probe, last, rng.uniform(0.2, 0.6))
            emu.proc.send_signal(signal.SIGKILL)
            killed_at = time.monotonic()
            emu.proc.wait(timeout=10)
        written.update(n for _, n in acked)
        last = acked[-1][1]
        old_enough = [n for t, n in acked if t <= killed_at - INTERVAL_MS / 1000 - SLACK_S]
        floor = old_enough[-1] if old_enough else 0
