"""The field link's lines: every wire the link carries, declared once against the cell's wiring
table (emulator/cell/wiring.py), with the frame and field that carries it. docs/services.md
shows `lines_table()` (a test keeps the two equal); a line naming a wiring signal that does not
exist fails at import.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from emulator.cell.wiring import INPUT_SIGNALS, OUTPUT_SIGNALS
from protocols.fieldlink import AXES


@dataclass(frozen=True, slots=True)
class FieldLine:
    """One wire (or a group, one per axis) as the link carries it: the frame and bit, the
    cell's wiring signal it is (emulator/cell/wiring.py, `{a}` = the axis), what it means."""

    name: str
    frame: str
    field: str
    signal: str
    meaning: str


_DRIVE_IN = "DriveInterval"
_DRIVE_OUT = "DriveState"
LINES: Final = (
    FieldLine("SON", _DRIVE_IN, "terminals b0", "servo_on", "servo on (all four drives)"),
    FieldLine(
        "LSP",
        _DRIVE_IN,
        "terminals b1",
        "-",
        "forward stroke end closed (the axis's "
        "max limit switch, normally closed, wired to the drive too)",
    ),
    FieldLine("LSN", _DRIVE_IN, "terminals b2", "-", "reverse stroke end closed (min limit)"),
    FieldLine("EM2", _DRIVE_IN, "terminals b3", "estop", "forced stop released (E-stop button)"),
    FieldLine("RES", _DRIVE_IN, "terminals b4", "drive_reset", "alarm reset (rising edge)"),
    FieldLine("CR", _DRIVE_IN, "terminals b5", "{a}_clear", "clear droop (w: the 1PG's CLR)"),
    FieldLine(
        "PP",
        _DRIVE_IN,
        "pp_pulses, levels b0",
        "{a}_pulse",
        "pulse train: complete pulses and rest level (w: the 1PG's FP)",
    ),
    FieldLine(
        "NP",
        _DRIVE_IN,
        "np_pulses, levels b1",
        "{a}_sign",
        "sign (direction) line (w: the 1PG's RP)",
    ),
    FieldLine(
        "zero stop",
        _DRIVE_IN,
        "levels b2-b3",
        "-",
        "the pulses stop at this drive's Z phase inside the interval (1; 2: with the clear "
        "signal), an interrupt-timed zero signal",
    ),
    FieldLine("OP", _DRIVE_OUT, "outputs b0", "{a}_zero", "encoder Z phase (w: to the 1PG's PG0)"),
    FieldLine("INP", _DRIVE_OUT, "outputs b1", "{a}_inp", "in position"),
    FieldLine("ALM", _DRIVE_OUT, "outputs b2", "{a}_alm", "no alarm (normally closed)"),
    FieldLine("RD", _DRIVE_OUT, "outputs b3", "servo_ready", "ready (the four in series)"),
    FieldLine("shaft", _DRIVE_OUT, "position_enc", "-", "shaft position to the mechanics, enc"),
    FieldLine(
        "DOG", "MechState", "switches b3k+0", "{a}_dog", "near-point DOG (k = 0..3: x, y, z, w)"
    ),
    FieldLine(
        "limit min",
        "MechState",
        "switches b3k+1",
        "x_front_limit, {a}_minus_limit",
        "min-side limit switch tripped",
    ),
    FieldLine(
        "limit max",
        "MechState",
        "switches b3k+2",
        "x_rear_limit, {a}_plus_limit",
        "max-side limit switch tripped",
    ),
    FieldLine("gripper", "MechInterval", "flags b0", "gripper", "gripper solenoid, ON = close"),
    FieldLine(
        "gripper closed", "MechState", "gripper_closed", "gripper_closed", "gripper closed sensor"
    ),
)


def _check_lines() -> None:
    """Every wiring signal a line names exists in the cell's wiring table, for at least one
    axis where it names `{a}` (checked at import)."""
    known = set(INPUT_SIGNALS) | set(OUTPUT_SIGNALS)
    for line in LINES:
        for sig in line.signal.split(", "):
            if sig != "-" and not any(sig.replace("{a}", a) in known for a in AXES):
                raise AssertionError(f"field line {line.name}: no wiring signal {sig!r}")


_check_lines()


def lines_table() -> str:
    """LINES as the Markdown table docs/services.md shows."""
    rows = ["| line | frame | field | wiring signal | meaning |", "|---|---|---|---|---|"]
    rows += [f"| {x.name} | {x.frame} | {x.field} | {x.signal} | {x.meaning} |" for x in LINES]
    return "\n".join(rows) + "\n"
