"""Wiring at cell level: the I/O table in docs/cell.md is the one the cell uses, and a wiring
mistake a HIL user wants caught shows as a mismatch between the PLC and the machine.

The mistake: the x drive left at PA13 = 0100h (forward/reverse pulse trains, the MR-J4-A
initial value) while the FX3U sends pulse + sign. By the PA13 decoding rule (docs/drive.md):
every pulse on PP counts forward whatever the sign line says, so a reverse move runs forward;
the sign line NP is read as the reverse train, its OFF→ON edge one stray reverse count.
"""

from __future__ import annotations

import re
from pathlib import Path

from emulator.cell.wiring import INPUT_SIGNALS, OUTPUT_SIGNALS
from tests.helpers.cell import (
    QUICK,
    X_DIV_PLS_PER_MM,
    X_REAR_LIMIT_MM,
    command,
    flag,
    homed_snapshot,
    make_cell,
    move,
    positions,
)

DOC = Path(__file__).resolve().parents[3] / "docs" / "cell.md"
MISWIRED = "[drives.x]\npa13 = 0x0100\n"


def doc_table(heading: str) -> dict[str, tuple[str, str]]:
    """The `| signal | device | meaning |` table under `heading` in docs/cell.md."""
    text = DOC.read_text("utf-8")
    start = text.index(heading)
    rows: dict[str, tuple[str, str]] = {}
    for line in text[start:].splitlines()[1:]:
        if rows and not line.startswith("|"):
            break
        m = re.fullmatch(r"\|\s*`([a-z_]+)`\s*\|\s*(X\d{3}|Y\d{3})\s*\|\s*(.+?)\s*\|", line)
        if m:
            rows[m.group(1)] = (m.group(2), m.group(3))
    return rows


def test_docs_input_table_equals_the_wiring() -> None:
    assert doc_table("### Inputs") == dict(INPUT_SIGNALS)


def test_docs_output_table_equals_the_wiring() -> None:
    assert doc_table("### Outputs") == dict(OUTPUT_SIGNALS)


def test_toml_reaches_the_drive() -> None:
    assert make_cell(QUICK, MISWIRED).drives["x"].params.pa13 == 0x0100
    assert make_cell(QUICK).drives["x"].params.pa13 == 0x0101  # the paper's pulse + sign


def test_miswired_x_homing_runs_away_in_the_plc_while_the_axis_stands() -> None:
    cell = make_cell(QUICK, MISWIRED)
    command(cell, "cmd_home")
    cell.step(3_000)
    # DPLSY ran x forward to its rear limit (forward pulses count right); DSZR's reverse
    # pulses count forward too, into the open LSP, so the shaft stays at the rear limit while
    # the PLC counts toward the origin at 50 kHz and never finds the DOG.
    x_mm = cell.encoder_in_command_pulses("x") / X_DIV_PLS_PER_MM
    assert x_mm > X_REAR_LIMIT_MM
    assert cell.memory.get_s32("D", 8340) < -100_000  # far behind the front limit
    assert flag(cell, "st_homing") and not flag(cell, "st_homed")


def test_miswired_x_reverse_move_runs_forward_while_the_plc_says_it_arrived() -> None:
    cell = make_cell(QUICK, MISWIRED)
    # Homing cannot complete with this mistake (above): take the homed state of the correctly
    # wired cell and keep this cell's x parameters, as if PA13 had been changed after homing.
    snap = homed_snapshot()
    snap["drives"]["x"]["params"] = cell.drives["x"].snapshot()["params"]
    cell.restore(snap)
    assert cell.drives["x"].params.pa13 == 0x0100
    move(cell, (20_000, 0, 0, 0), (20_000, 0, 0, 0), max_s=3.0)  # forward: right
    cell.step(300)
    assert abs(cell.encoder_in_command_pulses("x") - 20_000) <= 3.2
    move(cell, (10_000, 0, 0, 0), (20_000, 0, 0, 0), max_s=3.0)  # reverse: runs forward
    cell.step(300)
    assert positions(cell)[0] == 10_000
    assert flag(cell, "st_move_done") and flag(cell, "st_in_position")
    enc = cell.encoder_in_command_pulses("x")
    assert abs(enc - 30_000) <= 3.2  # 20,000 + 10,000 forward
    assert enc - positions(cell)[0] > 19_000  # the mismatch a HIL test must catch
