"""Compose `palletizer_plc_kinematics.il` from `palletizer.il` and `plc_kinematics_part.il`.

The PLC-side kinematics program is palletizer.il plus a few rungs and the float subroutines. Kept
as one composed file (a whole program a reader can load into the emulator or read top to bottom)
but written by this module, never by hand, so a fix to palletizer.il reaches both programs.
`python -m emulator.cell.program_compose` rewrites the shipped file; a test checks it is current.

The part file has three sections, each opened by a line `; @name`: `header` (the composed
program's opening comment), `move` (rungs placed just before palletizer.il's linked-move
section, so they run in the same place of the scan as that section's commands) and
`subroutines` (after FEND, which replaces palletizer.il's END).
"""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

BASE = "palletizer.il"
PART = "plc_kinematics_part.il"
COMPOSED = "palletizer_plc_kinematics.il"
MOVE_ANCHOR = "; ---------- linked absolute move ----------"
SECTIONS = ("header", "move", "subroutines")


class ComposeError(ValueError):
    """A part or base file without the structure the composition needs."""


def _programs() -> Path:
    return Path(str(resources.files("emulator.cell").joinpath("programs")))


def sections(part: str, file: str = PART) -> dict[str, list[str]]:
    """The part file's sections, by name; lines before the first section are its own comment."""
    found: dict[str, list[str]] = {}
    current: list[str] | None = None
    for n, line in enumerate(part.splitlines(), start=1):
        if line.startswith("; @"):
            name = line[3:].strip()
            if name not in SECTIONS or name in found:
                raise ComposeError(
                    f"{file}:{n}: section '{name}': expected each of {SECTIONS} once"
                )
            current = found[name] = []
        elif current is not None:
            current.append(line)
    missing = [s for s in SECTIONS if s not in found]
    if missing:
        raise ComposeError(f"{file}: missing section(s) {', '.join(missing)}")
    return {k: _trim(v) for k, v in found.items()}


def _trim(lines: list[str]) -> list[str]:
    """Without blank lines at either end."""
    while lines and not lines[0].strip():
        lines = lines[1:]
    while lines and not lines[-1].strip():
        lines = lines[:-1]
    return lines


def compose(base: str, part: str) -> str:
    """palletizer.il's text with the part's sections in their places."""
    s = sections(part)
    lines = _trim(base.splitlines())
    if not lines or lines[-1].strip() != "END":
        raise ComposeError(f"{BASE}: its last line must be END")
    anchors = [i for i, line in enumerate(lines) if line.strip() == MOVE_ANCHOR]
    if len(anchors) != 1:
        raise ComposeError(f"{BASE}: expected the line '{MOVE_ANCHOR}' once, found {len(anchors)}")
    at = anchors[0]
    out = [*s["header"], *lines[:at], *s["move"], "", *lines[at:-1], "FEND", ""]
    out += [*s["subroutines"], "END"]
    return "\n".join(out) + "\n"


def composed_from_sources() -> str:
    d = _programs()
    return compose((d / BASE).read_text("utf-8"), (d / PART).read_text("utf-8"))


def main() -> int:
    target = _programs() / COMPOSED
    target.write_text(composed_from_sources(), "utf-8")
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
