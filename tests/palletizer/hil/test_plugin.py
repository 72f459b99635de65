"""The installed pytest plugin, run as a user runs it: pytester writes a test file into a
fresh folder and runs pytest on it (the plugin comes in through its `pytest11` entry point,
nothing is imported by hand). Expected values: the contract's alarm bits and the e-stop's
reach (X014 read at the next scan: alarm bit 6 within 2 scans), a free port that a real
Modbus client (pyModbusTCP) reads the cell's status through.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from palletizer.hil.trace_files import read_vcd

QUIET = ("-p", "no:cacheprovider", "-p", "no:asyncio", "-p", "no:hypothesispytest")  # not needed

HEADER = """
import pytest

QUICK = {"x_mm": 1000.0, "y_deg": 10.0, "z_deg": 6.5, "w_deg": 6.0}
"""


def test_plugin_is_registered_by_its_entry_point(pytester: pytest.Pytester) -> None:
    result = pytester.runpytest("--fixtures", *QUIET)
    out = result.stdout.str()
    for name in ("cell", "plc", "expect", "faults", "trace", "emulator_server", "cell_config"):
        assert f"\n{name}" in out, name
    result = pytester.runpytest("--markers", *QUIET)
    assert (
        "@pytest.mark.cell(config=None, scan_us=None, start=None, homed=False"
        in result.stdout.str()
    )


def test_a_passing_and_a_failing_fault_test_with_the_trace_attached(
    pytester: pytest.Pytester,
) -> None:
    pytester.makepyfile(
        test_faults=HEADER
        + """
@pytest.mark.cell(start=QUICK)
def test_estop_mid_move(plc, faults, expect):
    plc.home()
    plc.start_move([300_000, 0, 0, 0], [60_000, 0, 0, 0])
    faults.after(0.5, "estop")
    met = expect(alarm="emergency stop", within_s=0.6)
    assert 16.5 < met < 17.2  # homing from QUICK (x: 1000 mm at 50 kHz, 18 mm of creep), + 0.5 s
    expect(flag="st_moving", value=False, within_scans=1)

@pytest.mark.cell(start=QUICK)
def test_wrong_alarm_expected(plc, faults, expect):
    plc.home()
    plc.start_move([300_000, 0, 0, 0], [60_000, 0, 0, 0])
    faults.after(0.5, "estop")
    expect(alarm="x drive alarm", within_s=0.6)
"""
    )
    result = pytester.runpytest(*QUIET, "--junitxml=out.xml")
    result.assert_outcomes(passed=1, failed=1)
    out = result.stdout.str()
    # the failure names the condition, and shows the recent trace of the signals involved
    assert "alarm bit 0 (x drive alarm) on not met within 600 scans" in out
    assert "alarm_code: 0 64@" in out  # what happened instead: bit 6, e-stop
    # the report carries the whole trace as a section, and the files
    assert "hil trace" in out
    vcd = pytester.path / ".hil-traces" / "test_faults.py_test_wrong_alarm_expected.vcd"
    assert vcd.is_file()
    dump = read_vcd(vcd)
    rise = next(t for t, v in dump["alarm_code"] if v == 64)
    estop_at = next(t for t, v in dump["st_estop"] if v)
    assert rise == estop_at
    moving_off = [t for t, v in dump["st_moving"] if not v][-1]
    assert moving_off == rise
    # JUnit XML names the trace files in the failed case's properties
    root = ET.parse(pytester.path / "out.xml").getroot()
    props = {p.get("name"): p.get("value") for p in root.iter("property")}
    assert props["hil_trace_vcd"] == str(vcd)


def test_marker_scan_period_and_cell_config_override(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(
        test_config=HEADER
        + """
@pytest.mark.cell(scan_us=500)
def test_half_ms_scan(cell, plc):
    assert cell.scan_period_ns == 500_000
    plc.step(10)
    assert cell.now_ns == 5_000_000

@pytest.fixture
def cell_config():
    from importlib import resources
    text = resources.files("cellspec").joinpath("data", "cell.toml").read_text("utf-8")
    return text + "\\n[plc]\\nscan_period_us = 2000\\n"

def test_override(cell):
    assert cell.scan_period_ns == 2_000_000
"""
    )
    pytester.runpytest(*QUIET).assert_outcomes(passed=2)


def test_bad_marker_is_a_usage_error(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(
        test_bad="""
import pytest

@pytest.mark.cell(scan_ms=2)
def test_x(cell):
    pass
"""
    )
    result = pytester.runpytest(*QUIET)
    assert "@pytest.mark.cell takes keywords" in result.stdout.str()


def test_emulator_server_serves_the_cell_to_a_real_modbus_client(
    pytester: pytest.Pytester,
) -> None:
    pytester.makepyfile(
        test_server="""
import time
import pytest
from pyModbusTCP.client import ModbusClient

@pytest.mark.cell(speed=None)
def test_client_sees_the_estop(emulator_server):
    client = ModbusClient(host=emulator_server.host, port=emulator_server.port,
                          auto_open=True, timeout=2.0)
    # D30 (alarm_code) is Modbus holding register 30 (docs/modbus.md)
    assert client.read_holding_registers(30, 1) == [0]
    emulator_server.fault("estop")
    deadline = time.monotonic() + 5.0
    while client.read_holding_registers(30, 1) != [64]:
        assert time.monotonic() < deadline, "the e-stop never reached D30"
    assert emulator_server.call(lambda c: c.estop_pressed) is True
    client.close()
"""
    )
    pytester.runpytest(*QUIET).assert_outcomes(passed=1)


def test_the_docs_example_runs_as_copied(pytester: pytest.Pytester) -> None:
    page = (Path(__file__).resolve().parents[3] / "docs" / "testing.md").read_text("utf-8")
    begin = page.index("<!-- BEGIN EXAMPLE: test_cell_faults.py -->")
    block = page[begin : page.index("<!-- END EXAMPLE -->")]
    code = block.split("```python\n", 1)[1].rsplit("```", 1)[0]
    pytester.makepyfile(test_cell_faults=code)
    pytester.runpytest(*QUIET).assert_outcomes(passed=3)
