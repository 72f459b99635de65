"""Scenario files: the shipped examples pass as their comments say, a wrong expectation
fails with the time and the value seen, bad files are refused with file, line, key and rule,
Modbus steps go through the real PDU handler, and a run is deterministic.

Expected values: the contract's alarm bits, the scenario texts' own numbers (the line of each
broken key is marked `# <-` in the text and found by the test), Modbus exception 02 for an
address outside the FX3U assignment (docs/modbus.md: nothing is assigned past R32767 at
0xAFFF).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

import pytest

from palletizer.cli import main
from palletizer.hil.scenario_file import ScenarioError, load_scenario, loads_scenario
from palletizer.hil.scenario_run import run_scenario
from palletizer.hil.trace_files import read_vcd, write_vcd

EXAMPLES = Path(__file__).resolve().parents[3] / "examples" / "scenarios"
QUICK = '''cell_extra = """
[start]
x_mm = 1000.0
y_deg = 10.0
z_deg = 6.5
w_deg = 6.0
"""'''


def test_every_example_scenario_passes_and_junit_counts_its_expectations(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files = sorted(EXAMPLES.glob("*.toml"))
    names = {f.stem for f in files}
    assert names >= {"blocked_axis", "estop_mid_move", "power_cut", "limit_switch", "wrong_pa13"}
    junit = tmp_path / "out.xml"
    assert main(["scenario", *map(str, files), "--junit", str(junit)]) == 0
    out = capsys.readouterr().out
    assert "FAIL " not in out
    root = ET.parse(junit).getroot()
    suites = {s.get("name"): s for s in root.iter("testsuite")}
    assert len(suites) == len(files)
    for f in files:
        expected = f.read_text().count("[[step.expect]]")
        suite = suites[load_scenario(f).name]
        assert int(suite.get("tests", -1)) == expected, f.name
        assert suite.get("failures") == "0"


def test_a_missed_expectation_fails_with_the_time_and_what_was_seen(tmp_path: Path) -> None:
    text = f"""
[scenario]
name = "e-stop is not a drive alarm"
{QUICK}
max_s = 5

[[step]]
at_s = 0.2
fault = "estop"
[[step.expect]]
alarm = "emergency stop"
within_scans = 2
[[step.expect]]
alarm = "x drive alarm"
within_ms = 50
"""
    result = run_scenario(loads_scenario(text, file="miss.toml"))
    assert not result.passed
    ok, miss = result.outcomes
    assert ok.passed and ok.met_ns == 201_000_000  # the scan after the e-stop at 0.200 s
    assert not miss.passed
    assert miss.message == "not met by 0.250 s; alarm_code was 64"
    path = tmp_path / "miss.toml"
    path.write_text(text)
    junit = tmp_path / "miss.xml"
    assert main(["scenario", str(path), "--junit", str(junit)]) == 1
    failure = next(ET.parse(junit).getroot().iter("failure"))
    assert failure.get("message") == "not met by 0.250 s; alarm_code was 64"


def test_modbus_steps_use_the_plc_pdu_handler() -> None:
    text = """
[scenario]
name = "modbus"
max_s = 1

[[step]]
at_s = 0.01
modbus = { function = 6, device = "D100", value = 1234, expect_exception = 0 }

[[step]]
after_s = 0.01
modbus = { function = 3, address = 0xB000, count = 1, expect_exception = 2 }
[[step.expect]]
signal = "D100"
value = 1234
"""
    result = run_scenario(loads_scenario(text))
    assert result.passed, result.report()
    assert result.log[0] == "0.010 s Modbus 06006404d2 -> 06006404d2"
    assert result.log[1].endswith("-> 8302")


SHORT = f"""
[scenario]
name = "short"
{QUICK}
max_s = 3
[[step]]
at_s = 0.0
command = "cmd_home"
[[step]]
at_s = 1.5
fault = "estop"
[[step.expect]]
flag = "st_estop"
within_scans = 2
"""


def test_same_scenario_same_trace(tmp_path: Path) -> None:
    scenario = loads_scenario(SHORT)
    for name in ("a.vcd", "b.vcd"):
        write_vcd(run_scenario(scenario).trace, tmp_path / name)
    assert (tmp_path / "a.vcd").read_bytes() == (tmp_path / "b.vcd").read_bytes()


def test_cell_file_is_read_relative_to_the_scenario(tmp_path: Path) -> None:
    cell = resources.files("cellspec").joinpath("data", "cell.toml").read_text("utf-8")
    (tmp_path / "slow_scan.toml").write_text(cell + "\n[plc]\nscan_period_us = 2000\n")
    (tmp_path / "s.toml").write_text("""
[scenario]
name = "2 ms scan"
cell = "slow_scan.toml"
max_s = 1
[[step]]
at_s = 0.1
command = "home"
[[step.expect]]
flag = "st_homing"
within_scans = 1
""")
    result = run_scenario(load_scenario(tmp_path / "s.toml"))
    assert result.passed
    assert result.outcomes[0].met_ns == 102_000_000  # one 2 ms scan after 0.100 s
    assert result.trace.times_ns[1] == 2_000_000


BAD = [
    ("[scenario]\nname = 'x'\nmax_s = -1  # <-\n", "scenario.max_s", "a number ≥ 0"),
    ("[scenario]\nname = 'x'\ncolour = 1  # <-\n", "scenario.colour", "unknown key"),
    (
        "[scenario]\nname = 'x'\n[[step]]\nat_s = 1\ncommand = 'cmd_fly'  # <-\n",
        "step[0].command",
        "one of cmd_home",
    ),
    (
        "[scenario]\nname = 'x'\n[[step]]\nat_s = 1\n[[step]]\nat_s = 2\nfault = 'drive_block'\n"
        "axis = 'q'  # <-\n",
        "step[1].axis",
        "needs axis = x, y, z or w",
    ),
    (
        "[scenario]\nname = 'x'\n[[step]]\nat_s = 1\nfault = 'meteor'  # <-\n",
        "step[0].fault",
        "a fault of the table (power_off",
    ),
    (
        "[scenario]\nname = 'x'\n[[step]]\nat_s = 1\n[[step.expect]]\nflag = 'st_homed'\n"
        "within_ms = 5\nwithin_s = 1  # <-\n",
        "step[0].expect[0].within_s",
        "one window",
    ),
    (
        "[scenario]\nname = 'x'\n[[step]]\nat_s = 1\n[[step.expect]]\n"
        "alarm = 'x drive alram'  # <-\n",
        "step[0].expect[0].alarm",
        "not an alarm of the",
    ),
    (
        "[scenario]\nname = 'x'\n[[step]]  # <-\ncommand = 'home'\n",
        "step[0].at_s",
        "exactly one of at_s, after_s or when",
    ),
    (
        "[scenario]\nname = 'x'\n[[step]]\nat_s = 2\n[[step]]\nat_s = 1  # <-\n",
        "step[1].at_s",
        "must not go back in time",
    ),
    (
        "[scenario]\nname = 'x'\n[[step]]\nat_s = 1\nwrite = { D100 = 1.5 }  # <-\n",
        "step[0].write",
        "an integer or true/false",
    ),
    ("[scenario]\nname = 'x'\ntrace = ['freq:q']  # <-\n", "scenario.trace", "axis 'q'"),
    ("[scenario]\nname = 'x'\n[[step]\n# <-\n", None, "not valid TOML"),
]


@pytest.mark.parametrize(("text", "key", "rule"), BAD)
def test_bad_scenarios_name_file_line_key_and_rule(text: str, key: str | None, rule: str) -> None:
    marked = next(i for i, line in enumerate(text.splitlines(), 1) if "# <-" in line)
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, file="bad.toml")
    message = str(info.value)
    if key is None:  # tomllib's own position
        assert message.startswith("bad.toml:"), message
    else:
        assert message.startswith(f"bad.toml:{marked}: {key}: "), message
    assert rule in message, message


def test_bad_scenario_file_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[scenario]\nname = 'x'\nmax_s = 'soon'\n")
    assert main(["scenario", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"palletizer scenario: error: {path}:3: scenario.max_s: value 'soon' "
                   "breaks the rule: a number ≥ 0")  # fmt: skip


def test_trace_command_for_a_scenario_writes_a_vcd_read_back(tmp_path: Path) -> None:
    vcd = tmp_path / "blocked.vcd"
    code = main(["trace", "--signals", "alarm_code,droop:y,freq:y", "--vcd", str(vcd),
                 "--scenario", str(EXAMPLES / "blocked_axis.toml")])  # fmt: skip
    assert code == 0
    dump = read_vcd(vcd)
    assert set(dump) == {"alarm_code", "droop_y", "freq_y"}
    alarm_at = next(t for t, v in dump["alarm_code"] if v == 2)  # bit 1: y drive alarm
    droop_before = [v for t, v in dump["droop_y"] if t < alarm_at]
    # AL.52 trips when the droop passes PC43 = 3 rev = 30,000 command pulses (PA05 = 10000)
    assert max(abs(v) for v in droop_before) > 30_000  # type: ignore[arg-type]


def test_trace_command_for_a_job(tmp_path: Path) -> None:
    vcd = tmp_path / "job.vcd"
    assert main(["trace", "--signals", "st_homed,st_gripped,boxes_placed", "--vcd", str(vcd),
                 "--boxes", "1"]) == 0  # fmt: skip
    dump = read_vcd(vcd)
    assert [v for _, v in dump["st_homed"]] == [False, True]
    assert [v for _, v in dump["st_gripped"]] == [False, True, False]  # one box: grip, release
    assert dump["boxes_placed"][-1][1] == 1


def test_trace_command_refuses_a_bad_signal(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["trace", "--signals", "st_homed,enc:q", "--vcd", "x.vcd"]) == 2
    assert "enc:q" in capsys.readouterr().err
