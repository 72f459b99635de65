"""The whole pallet, end to end: `palletizer emulator` and `palletizer hmi` as separate processes.

One run of the full 27-box job at 15× real time (about 360 s simulated). Expected values come
from the paper (27 boxes of a 3 × 3 × 3 pallet, ten segments per box), the cell description
(cellspec/data/cell.toml, read with tomllib) and the PLC itself read with pyModbusTCP at the
addresses of docs/modbus.md; run_job's per-move check (every arrival equals its planned pulse
coordinate, or the job stops with exit 1) is what a zero exit code vouches for, and
tests/hmi/test_client_inprocess.py compares the arrivals with the plan one by one.
"""

from __future__ import annotations

import re
import signal
import tomllib
from importlib import resources

from tests.helpers.e2e import ModbusProbe, hmi, running_emulator

CELL = tomllib.loads(resources.files("cellspec").joinpath("data/cell.toml").read_text("utf-8"))
BOXES = CELL["pallet"]["rows"] * CELL["pallet"]["columns"] * CELL["pallet"]["layers"]
SCAN_PERIOD_S = 0.001  # FX3U scan, the cell's default (cell.toml sets none)
# Current-value registers (docs/hardware.md#fx3u-positioning): Y000 = x D8340, Y001 = z D8350, Y002
# = y D8360; the paper's order x→Y0, z→Y1, y→Y2.
CURRENT_VALUE_D = {"x": 8340, "z": 8350, "y": 8360}
BOXES_PLACED_D = 500


def test_full_pallet_over_modbus_between_processes() -> None:
    assert BOXES == 27  # the paper's example pallet
    with running_emulator(speed="15") as emu:
        assert "speed 15x" in emu.banner and emu.host == "127.0.0.1"

        home = hmi(emu.port, "home")
        assert home.returncode == 0, home.stderr
        assert "homed; positions (pls): (0, 0, 0, 0)" in home.stdout  # DSZR clears them

        job = hmi(emu.port, "run", timeout_s=240)
        assert job.returncode == 0, job.stderr[-2000:]
        # 27 of 27 on the PLC's own counter; one approach move to P, then ten per box
        assert f"job done: {BOXES} of {BOXES} boxes placed (PLC counter), " in job.stdout
        assert f"{1 + 10 * BOXES} moves" in job.stdout
        progress = [ln for ln in job.stderr.splitlines() if "boxes" in ln]
        assert [re.search(r"(\d+)/27 boxes", ln)[1] for ln in progress] == [  # type: ignore[index]
            str(k) for k in range(1, BOXES + 1)
        ]

        status = hmi(emu.port, "status")
        assert status.returncode == 0, status.stderr
        assert f"boxes placed: {BOXES}" in status.stdout.splitlines()
        assert "alarms: none" in status.stdout

        teach = hmi(emu.port, "teach")
        assert teach.returncode == 0, teach.stderr
        taught = tomllib.loads(teach.stdout)  # the output is TOML lines

        with ModbusProbe(emu) as probe:
            assert probe.words(BOXES_PLACED_D, 1) == [BOXES]
            plc = {axis: probe.s32(d) for axis, d in CURRENT_VALUE_D.items()}

        assert taught == {f"{a}_pls": plc[a] for a in ("x", "y", "z")}
        # every box's cycle ends at P, the taught start point
        start = CELL["teach"]["start"]
        assert taught == {k: start[k] for k in ("x_pls", "y_pls", "z_pls")}

        code, out, err = emu.stop(signal.SIGINT)
    assert code == 0, err
    m = re.search(r"stopped after (\d+\.\d{3}) s of virtual time, (\d+) scans", out)
    assert m is not None, out
    virtual_s, scans = float(m[1]), int(m[2])
    assert abs(virtual_s - scans * SCAN_PERIOD_S) < 0.0005  # one clock, whole scans
    assert err == ""
