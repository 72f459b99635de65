"""The installed `palletizer` script: help texts, and bad input refused with exit 2 and a
message naming what was wrong (the flag, the file, file:line:column for a program)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers.e2e import run, running_emulator

HMI_OPERATIONS = ["home", "teach", "move", "grip", "release", "run", "status", "reset"]


@pytest.mark.parametrize(
    ("args", "mentions"),
    [
        ((), ["plan", "emulator", "hmi", "demo"]),
        (
            ("emulator",),
            ["--config", "--program", "--host", "--port", "--unit", "--speed", "--print-config"],
        ),
        (("hmi",), ["--host", "--port", "--unit", "--timeout", *HMI_OPERATIONS]),
        (("demo",), ["--boxes", "--speed", "--config", "--json"]),
    ],
)
def test_help_exits_0_and_mentions_the_options(args: tuple[str, ...], mentions: list[str]) -> None:
    done = run(*args, "--help")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"usage: palletizer {' '.join(args)}".rstrip())
    for word in mentions:
        assert word in done.stdout, word


def test_emulator_port_out_of_range_exits_2() -> None:
    done = run("emulator", "--port", "70000")
    assert done.returncode == 2
    assert "--port 70000" in done.stderr and "0-65535" in done.stderr
    assert "Traceback" not in done.stderr


def test_emulator_missing_config_exits_2_naming_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "missing.toml"
    done = run("emulator", "--config", str(missing), "--port", "0")
    assert done.returncode == 2
    assert done.stderr.startswith("palletizer emulator: error: ")
    assert str(missing) in done.stderr
    assert done.stdout == ""  # it never started listening


def test_emulator_bad_program_exits_2_with_file_line_column(tmp_path: Path) -> None:
    program = tmp_path / "bad.il"
    # line 2: "OUT " is four characters, so the bad operand starts in column 5;
    # Y devices are octal, Y009 does not exist (docs/hardware.md#fx3u-devices)
    program.write_text("LD X000\nOUT Y009\nEND\n", encoding="utf-8")
    done = run("emulator", "--program", str(program), "--port", "0")
    assert done.returncode == 2
    assert f"{program}:2:5:" in done.stderr
    assert "Y009" in done.stderr
    assert done.stdout == ""


def test_a_second_emulator_on_the_same_port_exits_2_cannot_listen() -> None:
    with running_emulator() as first:
        done = run("emulator", "--port", str(first.port), timeout_s=20)
        assert first.proc.poll() is None  # the first one is unharmed
    assert done.returncode == 2
    assert f"cannot listen on 127.0.0.1:{first.port}" in done.stderr
    assert "Modbus TCP on" not in done.stdout
