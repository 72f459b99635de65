"""`palletizer emulator` input bounds: every numeric flag and every input file is refused with
one line naming the flag or file (exit 2), before the emulator listens."""

from __future__ import annotations

from pathlib import Path

import pytest

from palletizer.cli import build_parser, main
from protocols.modbus_access import WriteScope


@pytest.mark.parametrize(
    ("args", "flag", "why"),
    [
        (("--speed", "4e-7"), "--speed", "0.001-100000"),  # was ZeroDivisionError after listening
        (("--speed", "1e9"), "--speed", "0.001-100000"),
        (("--speed", "nan"), "--speed", "0.001-100000"),
        (("--speed", "-1"), "--speed", "0.001-100000"),
        (("--unit", "0"), "--unit", "1-247"),
        (("--unit", "248"), "--unit", "1-247"),
        (("--unit", "-1"), "--unit", "1-247"),
        (("--port", "-1"), "--port", "0-65535"),
        (("--idle-timeout", "-1"), "--idle-timeout", "0 (off) to 86400 s"),
        (("--idle-timeout", "inf"), "--idle-timeout", "0 (off) to 86400 s"),
        (("--max-connections", "0"), "--max-connections", "1-512"),
        (("--max-connections", "100000"), "--max-connections", "1-512"),
        (("--allow-from", "10.0.0.0/33"), "--allow-from", "not an IP address or CIDR"),
        (("--allow-from", "10.0.0.0/8,"), "--allow-from", "empty network"),
        (("--writable", "some"), "--writable", "invalid choice"),
    ],
)
def test_bad_flags_exit_2_with_one_line(
    args: tuple[str, ...], flag: str, why: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(["emulator", *args])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]  # argparse: usage line(s), then one error line
    assert f"argument {flag}" in last and why in last, err
    assert "Traceback" not in err


@pytest.mark.parametrize("flag", ["--config", "--program"])
def test_dev_zero_is_refused_at_the_size_limit(
    flag: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["emulator", flag, "/dev/zero", "--port", "0"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("palletizer emulator: error: /dev/zero: ")
    assert f"larger than {1024 * 1024} bytes" in lines[0]
    assert captured.out == ""  # it never listened


def test_a_file_just_over_the_limit_is_refused_and_one_at_it_is_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (1024 * 1024) + b"\n")
    assert main(["emulator", "--config", str(big), "--port", "0"]) == 2
    assert "larger than" in capsys.readouterr().err
    at_limit = tmp_path / "at_limit.toml"
    # read whole, then the cell file's rules apply (one bad key, so the emulator does not start)
    rule = b"[pallet]\nrows = 0\n"
    at_limit.write_bytes(rule + b"#" * (1024 * 1024 - len(rule) - 1) + b"\n")
    assert main(["emulator", "--config", str(at_limit), "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert "larger than" not in err and f"{at_limit}:pallet.rows" in err


def test_not_utf8_program_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = tmp_path / "p.il"
    program.write_bytes(b"LD X000\xff\n")
    assert main(["emulator", "--program", str(program), "--port", "0"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and f"{program}: the program is not UTF-8 text" in lines[0]


def test_good_access_flags_parse() -> None:
    args = build_parser().parse_args(
        ["emulator", "--allow-from", "10.0.0.0/8,127.0.0.1", "--read-only",
         "--writable", "contract", "--idle-timeout", "30", "--max-connections", "256",
         "--speed", "0.001"]
    )  # fmt: skip
    assert [str(n) for n in args.allow_from] == ["10.0.0.0/8", "127.0.0.1/32"]
    assert args.read_only and WriteScope(args.writable) is WriteScope.CONTRACT
    assert (args.idle_timeout, args.max_connections, args.speed) == (30.0, 256, 0.001)
    assert build_parser().parse_args(["emulator", "--idle-timeout", "0"]).idle_timeout is None
