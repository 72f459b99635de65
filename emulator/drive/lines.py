"""MR-J4-A command input: how the drive reads PP/NP under PA13 (HW row "PA13", tag R).

Everything that turns a line's summary (a LineSignal per interval) into command counts, and
the count the AL.35 frequency check uses, lives here; docs/drive.md ("Line decoding") shows the
rules and the wiring-mistake matrix.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from emulator.signals import LineSignal

# PA13 digit 1: command input form (HW, R).
PA13_FORM_TRAINS = 0  # forward / reverse pulse trains (PP forward, NP reverse)
PA13_FORM_SIGN = 1  # pulse train + sign (PP pulses, NP direction)
PA13_FORM_AB = 2  # A/B phase ×4 (PP = A, NP = B)
# PA13 digit 3: input filter, the highest line frequency accepted, pulses/s (HW, R).
FILTER_LIMIT_PPS = (4_000_000, 1_000_000, 500_000, 200_000)


def pa13_form(pa13: int) -> int:
    """Digit 1 of PA13: one of PA13_FORM_TRAINS, PA13_FORM_SIGN, PA13_FORM_AB."""
    return pa13 & 0xF


def pa13_filter_pps(pa13: int) -> int:
    """The input filter's frequency limit that digit 3 of PA13 selects, pulses/s."""
    return FILTER_LIMIT_PPS[(pa13 >> 8) & 0xF]


# (prev_pp, prev_np, pp, np) -> (forward count, reverse count, line pulses): the counts the
# drive takes from one interval, and the interval's pulse count the AL.35 check compares with
# the limit (the larger of the lines the form counts; PP only for pulse + sign).
LineDecoder = Callable[[bool, bool, LineSignal, LineSignal], tuple[int, int, int]]


def line_decoder(pa13: int) -> LineDecoder:
    """The decoder for PA13's form and logic (docs/drive.md), chosen once per parameter set.

    A rest-level change happens at the start of the interval, before its pulses (a PLC sets
    the sign before it pulses). Positive logic counts OFF→ON edges, negative logic ON→OFF, so
    a complete pulse counts once in either logic and a rest-level change counts only with the
    matching polarity."""
    form, negative = pa13_form(pa13), bool(pa13 & 0xF0)
    if form == PA13_FORM_AB:
        return partial(_decode_ab, negative)
    if form == PA13_FORM_SIGN:
        return partial(_decode_sign, negative)
    return partial(_decode_trains, negative)


def decode_lines(
    pa13: int, prev_pp: bool, prev_np: bool, pp: LineSignal, np: LineSignal
) -> tuple[int, int]:
    """(forward, reverse) counts the drive takes from one interval under PA13 (line_decoder)."""
    forward, reverse, _ = line_decoder(pa13)(prev_pp, prev_np, pp, np)
    return forward, reverse


def _decode_sign(
    negative: bool, prev_pp: bool, prev_np: bool, pp: LineSignal, np: LineSignal
) -> tuple[int, int, int]:
    """Pulse train + sign: PP pulses (+ a counted PP rest edge); NP ON = forward in positive
    logic (R). Only PP's pulses count toward AL.35 (NP is a level)."""
    pulses = pp.pulses
    count = pulses + (pp.level != prev_pp and pp.level != negative)  # (a bool adds 0 or 1)
    return (count, 0, pulses) if np.level != negative else (0, count, pulses)


def _decode_trains(
    negative: bool, prev_pp: bool, prev_np: bool, pp: LineSignal, np: LineSignal
) -> tuple[int, int, int]:
    """Forward / reverse pulse trains: PP forward, NP reverse, each with a counted rest edge."""
    forward = pp.pulses + (pp.level != prev_pp and pp.level != negative)
    reverse = np.pulses + (np.level != prev_np and np.level != negative)
    return forward, reverse, max(pp.pulses, np.pulses)


def _decode_ab(
    negative: bool, prev_a: bool, prev_b: bool, pp: LineSignal, np: LineSignal
) -> tuple[int, int, int]:
    """A/B phase ×4 (PP = A, NP = B); forward = A leads B: 00→10→11→01 (R, docs/drive.md)."""
    a0, b0 = prev_a != negative, prev_b != negative  # effective levels
    a1, b1 = pp.level != negative, np.level != negative
    net = 0
    if a1 != a0:  # A edge with B steady at b0
        net += (1 if a1 else -1) * (-1 if b0 else 1)
    if b1 != b0:  # B edge with A at its new level
        net += (1 if b1 else -1) * (1 if a1 else -1)
    both = min(pp.pulses, np.pulses)  # one channel alone dithers: +1 −1 per pulse
    net += -4 * both if negative else 4 * both  # no phase in the summary: A leads (R)
    busiest = max(pp.pulses, np.pulses)
    return (net, 0, busiest) if net >= 0 else (0, -net, busiest)
