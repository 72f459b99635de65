"""--config FILE holds only the keys to change; --print-config prints the merged description as
TOML (parsed back here with tomllib), on every command that takes --config; a bad key still
names file, key, value and rule. Expected defaults are read from the shipped cell.toml."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

import pytest

from palletizer.cli import main

DEFAULTS = tomllib.loads(resources.files("cellspec").joinpath("data/cell.toml").read_text("utf-8"))

COMMANDS = [["plan"], ["emulator"], ["demo"], ["hmi", "run"], ["hmi", "move", "0", "0", "0"],
            ["hmi", "status"]]  # fmt: skip


@pytest.mark.parametrize("command", COMMANDS, ids=" ".join)
def test_print_config_shows_the_file_over_the_defaults(
    command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "mine.toml"
    cfg.write_text("[plc]\nscan_period_us = 500\n[pallet]\nlx_mm = 310.0\n", encoding="utf-8")
    assert main([*command, "--config", str(cfg), "--print-config"]) == 0
    merged = tomllib.loads(capsys.readouterr().out)
    assert merged["plc"]["scan_period_us"] == 500
    assert merged["pallet"]["lx_mm"] == 310.0
    assert merged["pallet"]["ly_mm"] == DEFAULTS["pallet"]["ly_mm"]  # untouched: the default
    assert merged["geometry"] == DEFAULTS["geometry"]


def test_print_config_without_a_file_is_the_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "--print-config"]) == 0
    assert tomllib.loads(capsys.readouterr().out) == DEFAULTS


@pytest.mark.parametrize("command", [["plan"], ["emulator"]], ids=" ".join)
def test_a_bad_layered_key_names_file_key_value_and_rule(
    command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[plc]\nscan_period_us = -5\n[pallet]\nrows = -1\n"
                   if command == ["plan"] else "[plc]\nscan_period_us = -5\n")  # fmt: skip
    assert main([*command, "--config", str(cfg), "--print-config"]) == 2
    err = capsys.readouterr().err
    key = "pallet.rows: value -1" if command == ["plan"] else "plc.scan_period_us: value -5"
    assert f"{cfg}:{key} breaks the rule: must be ≥" in err
