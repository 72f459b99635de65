"""The emulator's sections of the cell description: defaults, overrides and refusals.

Each refusal must name the file, the key and the value, and nothing is half-applied (a failing
load returns no description at all)."""

from __future__ import annotations

import pytest

from cellspec.devices import parse_device
from cellspec.errors import ConfigError
from cellspec.loader import load_cell, loads_cell
from emulator.cell.config import EmulatorConfig, emulator_config

DEFAULT = emulator_config(load_cell())
TEXT = (
    __import__("importlib.resources", fromlist=["files"])
    .files("cellspec")
    .joinpath("data/cell.toml")
    .read_text(encoding="utf-8")
)


def load(extra: str) -> EmulatorConfig:
    """The emulator's sections are read when a Cell is built: `emulator_config` is that step."""
    return emulator_config(loads_cell(TEXT + "\n" + extra, file="cell-under-test.toml"))


def refusal(extra: str) -> str:
    with pytest.raises(ConfigError) as info:
        load(extra)
    return str(info.value)


def test_the_sections_are_optional_and_default_to_the_papers_wiring() -> None:
    emu = DEFAULT
    assert emu.plc.scan_period_ns == 1_000_000
    assert emu.io.outputs["x_pulse"] == parse_device("Y000")
    assert emu.io.outputs["x_sign"] == parse_device("Y010")
    assert emu.io.outputs["z_pulse"] == parse_device("Y001")  # the paper's Fig. 6: x Y0, z Y1, y Y2
    assert emu.io.outputs["y_pulse"] == parse_device("Y002")
    assert emu.io.inputs["x_dog"] == parse_device("X000")  # DSZR X000 X001 Y000 M200
    assert emu.io.inputs["x_zero"] == parse_device("X001")
    for axis in "xyzw":
        drive = emu.drives[axis]
        assert drive.pa13 & 0xF == 1  # pulse train + sign (paper section 3)
        # the axis's pulses_per_rev as PA05, selected by PA21's digit 4 (its initial value)
        assert drive.pa05 == getattr(load_cell().axes, axis).pulses_per_rev
        assert drive.pa21 == 0x1001


def test_a_drive_gear_equal_to_the_axis_pulses_per_rev_is_accepted() -> None:
    # 4,194,304 / 10,000 = 262,144 / 625: PA06/PA07 give the same gear as PA05 = 10000
    drive = load("[drives.x]\npa21 = 0x0001\npa06 = 262144\npa07 = 625\n").drives["x"]
    cmx, cdv = drive.gear()
    assert (cmx, cdv) == (262_144, 625)
    assert 10_000 * cmx == 4_194_304 * cdv


def test_overrides_apply() -> None:
    cell = load(
        "[plc]\nscan_period_us = 500\n"
        '[io.inputs]\nx_dog = "X030"\n'
        "[drives.y]\npa10 = 50\nkp_rad_s = 20.0\n"
        "[switches.x]\ndog_max = 16.0\n"
        "[start]\nx_mm = 10.0\n"
        "[gripper]\nclose_time_ms = 300\n"
    )
    emu = cell
    assert emu.plc.scan_period_ns == 500_000
    assert emu.io.inputs["x_dog"] == parse_device("X030")
    assert emu.drives["y"].pa10 == 50 and emu.drives["y"].kp_rad_s == 20.0
    assert emu.drives["x"] == DEFAULT.drives["x"]
    assert emu.switches.x.dog_max == 16.0
    assert emu.switches.x.dog_min == DEFAULT.switches.x.dog_min
    assert emu.start.x_mm == 10.0 and emu.start.y_deg == DEFAULT.start.y_deg
    assert emu.gripper_close_time_ms == 300


@pytest.mark.parametrize(
    ("extra", "key", "words"),
    [
        ("[plc]\nscan_period_us = 50\n", "plc.scan_period_us", ["50", "≥ 100"]),
        ("[plc]\nscan_us = 1000\n", "plc.scan_us", ["unknown key"]),
        ('[io.inputs]\nx_doq = "X030"\n', "io.inputs.x_doq", ["unknown signal"]),
        ('[io.inputs]\nx_dog = "Y030"\n', "io.inputs.x_dog", ["Y030", "X device"]),
        ('[io.inputs]\nx_dog = "X018"\n', "io.inputs.x_dog", ["X018", "octal"]),
        ('[io.inputs]\nx_dog = "X001"\n', "io.inputs", ["X001", "one device per signal"]),
        ('[io.outputs]\nx_pulse = "Y003"\n', "io.outputs", ["Y000, Y001 and Y002"]),
        ('[io.outputs]\nx_clear = "Y007"\n', "io.outputs.x_clear", ["Y007", "Y004"]),
        ("[drives.x]\npa13 = 0x0005\n", "drives.x.pa13", ["5", "PA13"]),
        ("[drives.x]\npc24 = 3\n", "drives.x.pc24", ["renamed pc43", "function-selection"]),
        ("[drives.x]\npc43 = 1001\n", "drives.x.pc43", ["1001", "PC43", "1..1000"]),
        ("[drives.x]\npa10 = -1\n", "drives.x.pa10", ["-1", "≥ 0"]),
        ("[drives.x]\npa05 = 500\n", "drives.x.pa05", ["500", "1000..1000000"]),
        ("[drives.x]\npa05 = 5000\n", "drives.x.pa05", ["5000", "pulses_per_rev is 10000"]),
        ("[drives.x]\npa21 = 0x2001\n", "drives.x.pa21", ["8193", "PA21=0x2001"]),
        ("[drives.x]\npa21 = 0x0001\n", "drives.x.pa06", ["once per 4194304", "262144/625"]),
        ("[drives.x]\npa21 = 1\npa06 = 9000\n", "drives.x.pa06", ["9000", "CMX/CDV"]),
        ("[drives.q]\npa10 = 1\n", "drives.q", ["unknown key"]),
        ("[switches.x]\ndog_min = 50.0\n", "switches.x", ["dog_min < dog_max"]),
        ("[start]\nx_mm = 5000.0\n", "start.x_mm", ["5000", "hard stops"]),
        ("[gripper]\nclose_time_ms = 1.5\n", "gripper.close_time_ms", ["integer"]),
        ("[gripper]\nforce_n = 3\n", "gripper.force_n", ["3", "unknown key"]),
    ],
)
def test_refusals_name_file_key_value_and_rule(extra: str, key: str, words: list[str]) -> None:
    message = refusal(extra)
    assert message.startswith(f"cell-under-test.toml:{key}"), message
    for word in words:
        assert word in message, (word, message)


def test_the_loader_passes_the_sections_through_and_the_cell_refuses_them() -> None:
    """The HMI side loads a description without reading the emulator's sections (it never
    loads a device model); the same file is refused, naming file and key, when a Cell is built."""
    from emulator.cell import Cell

    desc = loads_cell(TEXT + "\n[drives.x]\npa10 = -1\n", file="cell-under-test.toml")
    assert desc.emulator_sections == {"drives": {"x": {"pa10": -1}}}
    with pytest.raises(ConfigError, match=r"^cell-under-test.toml:drives.x.pa10"):
        Cell(desc)
