"""Argument types shared by every `palletizer` subcommand: each refusal names the flag and
the rule, and argparse turns it into exit status 2."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path


def whole_number(flag: str, *, low: int, high: int | None = None) -> Callable[[str], int]:
    """An integer low..high (high None: no upper bound)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} {text!r}: not a whole number") from None
        if value < low or (high is not None and value > high):
            rule = f"≥ {low}" if high is None else f"{low}-{high}"
            raise argparse.ArgumentTypeError(f"{flag} {value}: must be {rule}")
        return value

    return parse


def positive_seconds(flag: str) -> Callable[[str], float]:
    """A duration > 0 s (finite)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} {text!r}: not a number of seconds") from None
        if not 0 < value < math.inf:
            raise argparse.ArgumentTypeError(f"{flag} {text!r}: must be > 0 s")
        return value

    return parse


SPEED_MIN = 0.001  # a 1 ms scan every second; below it pacing loses its exact ratio
SPEED_MAX = 100_000.0  # beyond it paced equals free-running ("max")


def speed_factor(text: str) -> float | None:
    """--speed: a factor SPEED_MIN-SPEED_MAX, or "max" (free-running: as fast as the machine
    allows); "free" is accepted as another spelling of "max" (the standalone Modbus server's
    word)."""
    if text.strip().lower() in ("max", "free"):
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--speed {text!r}: expected a factor such as 1, 10, 0.5, or 'max'"
        ) from None
    if not SPEED_MIN <= value <= SPEED_MAX:
        raise argparse.ArgumentTypeError(
            f"--speed {text!r}: the factor must be {SPEED_MIN:g}-{SPEED_MAX:g} (or 'max')"
        )
    return value


def seconds_or_off(flag: str, *, high: float) -> Callable[[str], float | None]:
    """A duration 0-`high` s; 0 means off (None)."""

    def parse(text: str) -> float | None:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} {text!r}: not a number of seconds") from None
        if not 0 <= value <= high:
            raise argparse.ArgumentTypeError(f"{flag} {text!r}: must be 0 (off) to {high:g} s")
        return value or None

    return parse


boxes = whole_number("--boxes", low=1)


unit_id = whole_number("--unit", low=0, high=255)
"""--unit on the HMI: any Modbus unit id (the MBAP field is one byte, 0-255)."""


def add_config_options(p: argparse.ArgumentParser, *, help_text: str | None = None) -> None:
    """--config FILE (layered over the shipped defaults) and --print-config, as every command
    that reads a cell description takes them; `palletizer.cli.main` acts on --print-config."""
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help=help_text
        or "cell description TOML holding only the keys to change, layered over the shipped "
        "cellspec/data/cell.toml (default: that file alone)",
    )
    add_print_config(p)


def add_print_config(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--print-config",
        action="store_true",
        help="print the merged cell description (--config over the defaults) as TOML and exit",
    )
