"""palletizer_plc_kinematics.il is composed from palletizer.il and plc_kinematics_part.il
(emulator/cell/program_compose.py), so a fix to palletizer.il reaches both programs."""

from __future__ import annotations

import pytest

from emulator.cell import program_compose as pc

BASE = """; a base program
LD X0
OUT Y0
; ---------- linked absolute move ----------
LD X1
OUT Y1
END
"""
PART = """; the part's own comment
; @header
; composed
; @move
LD X2
OUT Y2
; @subroutines
P20
SRET
"""


def test_the_shipped_composed_program_is_up_to_date() -> None:
    shipped = (pc._programs() / pc.COMPOSED).read_text("utf-8")
    assert shipped == pc.composed_from_sources(), "run: python -m emulator.cell.program_compose"


def test_the_part_goes_in_its_three_places() -> None:
    out = pc.compose(BASE, PART).splitlines()
    assert out[0] == "; composed"
    move = out.index("; ---------- linked absolute move ----------")
    assert out[move - 3 : move] == ["LD X2", "OUT Y2", ""]  # just before the anchor
    assert out[1:4] == ["; a base program", "LD X0", "OUT Y0"]
    assert out[move + 1 :] == ["LD X1", "OUT Y1", "FEND", "", "P20", "SRET", "END"]


@pytest.mark.parametrize(
    ("base", "part", "message"),
    [
        (BASE, PART.replace("; @move\n", ""), "missing section(s) move"),
        (BASE, PART + "; @header\n", "section 'header': expected each of"),
        (BASE, PART.replace("; @subroutines", "; @subs"), "section 'subs'"),
        (BASE.replace("END\n", ""), PART, "its last line must be END"),
        (BASE.replace("linked absolute move", "move"), PART, "found 0"),
    ],
)
def test_a_part_or_base_without_the_structure_is_refused_saying_where(
    base: str, part: str, message: str
) -> None:
    with pytest.raises(pc.ComposeError, match=message.replace("(", r"\(").replace(")", r"\)")):
        pc.compose(base, part)
