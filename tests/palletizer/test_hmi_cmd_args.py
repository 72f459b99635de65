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
