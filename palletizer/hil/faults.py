"""The fault table: every fault a HIL test can inject into a running `Cell`, by name.

One row per fault: its name, whether it takes an axis, what it does to the cell, and what the
real cell would show. Scenarios (`fault = "drive_block"`, `axis = "y"`), the pytest plugin's
`faults` fixture and the CLI all read this table; a new fault hook is one `register(...)` call
(the table is a dict, so another module can extend it without touching this one).

Faults that live in the cell description (wrong drive parameters such as
``[drives.x] pa13 = 0x0100``) are not here: a scenario sets them with `cell_extra`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cellspec.errors import PalletizerError
from emulator.cell import Cell

AXES = ("x", "y", "z", "w")


class FaultError(PalletizerError):
    """A fault that is not in the table, or given without (or with a wrong) axis."""


@dataclass(frozen=True, slots=True)
class Fault:
    """One row of the fault table."""

    name: str
    apply: Callable[[Cell, str | None], None]  # (cell, axis or None)
    shows: str  # what the real cell would show
    takes_axis: bool = False


FAULTS: dict[str, Fault] = {}


def register(fault: Fault) -> Fault:
    """Add a row (a name already in the table is refused: faults are not silently replaced)."""
    if fault.name in FAULTS:
        raise FaultError(f"fault {fault.name!r} is already in the table")
    FAULTS[fault.name] = fault
    return fault


def apply_fault(cell: Cell, name: str, axis: str | None = None) -> None:
    """Inject fault `name` (with `axis` where the fault takes one) into `cell` now."""
    fault = FAULTS.get(name)
    if fault is None:
        raise FaultError(f"fault {name!r}: not in the fault table ({', '.join(FAULTS)})")
    if fault.takes_axis:
        if axis not in AXES:
            raise FaultError(f"fault {name!r} needs axis = one of x, y, z, w (got {axis!r})")
    elif axis is not None:
        raise FaultError(f"fault {name!r} takes no axis (got {axis!r})")
    fault.apply(cell, axis)


def _blocked(on: bool) -> Callable[[Cell, str | None], None]:
    def apply(cell: Cell, axis: str | None) -> None:
        assert axis is not None
        cell.drives[axis].set_blocked(on)

    return apply


for _row in (
    Fault(
        "power_off",
        lambda c, _: c.power_off(),
        "the PLC and the drives lose power: general devices and positions lost, latched "
        "ranges kept; the machine stands where it is",
    ),
    Fault(
        "power_on",
        lambda c, _: c.power_on(),
        "power back: the PLC re-enters RUN, homing is required again",
    ),
    Fault(
        "estop",
        lambda c, _: c.press_estop(True),
        "the e-stop button opens X014 and every drive's EM2: alarm bit 6, motion stops",
    ),
    Fault(
        "estop_release",
        lambda c, _: c.press_estop(False),
        "the e-stop button released (the alarm stays until cmd_reset)",
    ),
    Fault(
        "drive_block",
        _blocked(True),
        "the axis's shaft locks (a crash): the droop grows to PC24, AL.52, its drive-alarm bit",
        takes_axis=True,
    ),
    Fault("drive_unblock", _blocked(False), "the shaft turns freely again", takes_axis=True),
):
    register(_row)


def fault_table_text() -> str:
    """The table as text (for --help and the docs)."""
    return "\n".join(
        f"  {f.name:<14} {'axis' if f.takes_axis else '    '}  {f.shows}" for f in FAULTS.values()
    )
