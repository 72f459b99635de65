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
from protocols.cell_telemetry import CellFaults
from protocols.faults import DEFAULT_ALARM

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


def _via(act: Callable[[CellFaults, str | None], str]) -> Callable[[Cell, str | None], None]:
    """Apply through `protocols.cell_telemetry.CellFaults`: the same code the MQTT fault
    channel (protocols/faults.py, docs/services.md) uses, so a fault behaves the same whichever
    way it is injected."""

    def apply(cell: Cell, axis: str | None) -> None:
        act(CellFaults(cell), axis)

    return apply


def _axis(axis: str | None) -> str:
    assert axis is not None  # apply_fault checked it
    return axis


for _row in (
    Fault(
        "power_off",
        _via(lambda f, _: f.power(False)),
        "the PLC and the drives lose power: general devices and positions lost, latched "
        "ranges kept; the machine stands where it is (MQTT: fault/power)",
    ),
    Fault(
        "power_on",
        _via(lambda f, _: f.power(True)),
        "power back: the PLC re-enters RUN, homing is required again (MQTT: fault/power)",
    ),
    Fault(
        "estop",
        _via(lambda f, _: f.estop(True)),
        "the e-stop button opens X014 and every drive's EM2: alarm bit 6, motion stops "
        "(MQTT: fault/estop)",
    ),
    Fault(
        "estop_release",
        _via(lambda f, _: f.estop(False)),
        "the e-stop button released (the alarm stays until cmd_reset)",
    ),
    Fault(
        "drive_block",
        _via(lambda f, a: f.block_drive(_axis(a), True)),
        "the axis's shaft locks (a crash): the droop grows to the error-excessive level, "
        "AL.52, its drive-alarm bit (MQTT: fault/drive/<axis>/block)",
        takes_axis=True,
    ),
    Fault(
        "drive_unblock",
        _via(lambda f, a: f.block_drive(_axis(a), False)),
        "the shaft turns freely again",
        takes_axis=True,
    ),
    Fault(
        "drive_alarm",
        _via(lambda f, a: f.drive_alarm(_axis(a), DEFAULT_ALARM)),
        "the drive trips with AL.10 now: ALM off, RD off, its drive-alarm bit "
        "(MQTT: fault/drive/<axis>/alarm)",
        takes_axis=True,
    ),
    Fault(
        "encoder_error",
        _via(lambda f, a: f.encoder_error(_axis(a), True)),
        "AL.20, held while the encoder is broken (MQTT: fault/encoder/<axis>/error)",
        takes_axis=True,
    ),
):
    register(_row)


def fault_table_text() -> str:
    """The table as text (for --help and the docs)."""
    return "\n".join(
        f"  {f.name:<14} {'axis' if f.takes_axis else '    '}  {f.shows}" for f in FAULTS.values()
    )
