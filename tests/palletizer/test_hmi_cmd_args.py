"""`palletizer hmi` argument checks: a bad flag is refused by argparse (exit 2) naming the flag,
before any connection is tried (so no traceback from the socket layer, as --port 70000 gave)."""

from __future__ import annotations

import pytest

from palletizer.cli import main


@pytest.mark.parametrize(
    ("args", "flag", "why"),
    [
        (("--port", "70000", "status"), "--port", "1-65535"),
        (("--port", "0", "status"), "--port", "1-65535"),  # a client cannot connect to port 0
        (("--port", "x", "status"), "--port", "not a whole number"),
        (("--timeout", "0", "status"), "--timeout", "> 0"),
        (("--timeout", "nan", "status"), "--timeout", "> 0"),
        (("run", "--boxes", "0"), "--boxes", "≥ 1"),
        (("run", "--boxes", "two"), "--boxes", "not a whole number"),
        (("run", "--pace", "0"), "--pace", "must be > 0 and ≤ 1000"),
        (("run", "--pace", "nan"), "--pace", "must be > 0 and ≤ 1000"),
        (("run", "--pace", "slow"), "--pace", "not a number"),
    ],
)
def test_bad_flags_exit_2_naming_the_flag(
    args: tuple[str, ...], flag: str, why: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(["hmi", *args])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {flag}" in err and why in err


def test_good_flags_parse() -> None:
    from palletizer.cli import build_parser

    args = build_parser().parse_args(["hmi", "--port", "65535", "--timeout", "0.5", "run",
                                      "--boxes", "27"])  # fmt: skip
    assert (args.port, args.timeout, args.boxes, args.operation) == (65535, 0.5, 27, "run")
    assert args.pace == 1.0  # a real FX3U's pace, unless told
    assert build_parser().parse_args(["hmi", "run", "--pace", "0.1"]).pace == 0.1


@pytest.mark.parametrize("value", ["-1", "256", "999", "one"])
def test_unit_outside_0_255_exits_2_in_one_line(
    value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(["hmi", "status", "--unit", value])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --unit: --unit {value!r}" in err or f"--unit {value}: must be 0-255" in err
    assert "Traceback" not in err


def test_connection_options_after_the_operation_win() -> None:
    from palletizer.cli import build_parser

    parse = build_parser().parse_args
    after = parse(["hmi", "home", "--port", "5021", "--unit", "0", "--host", "10.0.0.2"])
    assert (after.host, after.port, after.unit, after.timeout) == ("10.0.0.2", 5021, 0, 3.0)
    before = parse(["hmi", "--port", "5022", "--timeout", "2", "status"])
    assert (before.host, before.port, before.unit, before.timeout) == ("127.0.0.1", 5022, 1, 2.0)
    both = parse(["hmi", "--port", "5022", "run", "--port", "5023"])
    assert both.port == 5023


OPERATION_OPTIONS = {
    "home": [], "teach": [], "grip": [], "release": [], "reset": [],
    "move": ["--config", "--print-config"],
    "run": ["--boxes", "--config", "--print-config", "--resume"],
    "status": ["--boxes", "--config", "--print-config"],
}  # fmt: skip


@pytest.mark.parametrize("operation", sorted(OPERATION_OPTIONS))
def test_each_operation_has_its_own_help(
    operation: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(["hmi", operation, "--help"])
    assert exited.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: palletizer hmi {operation} ")
    head, _, options = out.partition("options:")
    description = head.split("\n\n", 1)[1].strip()
    assert len(description) > 40  # a sentence of its own, not just the usage line
    for flag in ["--host", "--port", "--unit", "--timeout", *OPERATION_OPTIONS[operation]]:
        assert flag in options, flag


def test_emulator_unit_is_the_station_1_247(capsys: pytest.CaptureFixture[str]) -> None:
    from palletizer.cli import build_parser

    assert build_parser().parse_args(["emulator", "--unit", "7"]).station == 7
    with pytest.raises(SystemExit):
        build_parser().parse_args(["emulator", "--unit", "0"])
    assert "--unit 0: must be 1-247" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        build_parser().parse_args(["emulator", "--station", "1"])  # one name for one thing


def test_speed_free_is_documented_as_max(capsys: pytest.CaptureFixture[str]) -> None:
    from palletizer.cli import build_parser

    assert build_parser().parse_args(["demo", "--speed", "free"]).speed is None
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    assert "'free'" in " ".join(capsys.readouterr().out.split())
