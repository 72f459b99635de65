"""Argument types shared by every `palletizer` subcommand: each refusal names the flag and
the rule, and argparse turns it into exit status 2."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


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
    """--speed: a factor SPEED_MIN-SPEED_MAX, or "max" (free-running: as fast as possible)."""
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
