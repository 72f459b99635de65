"""The single-process cell's face on MQTT: every device's topics (`CellTelemetry`) and every
fault of the table (`CellFaults`), from the per-device definitions of
protocols/device_telemetry.py; protocols/mqtt.py only needs a `TelemetrySource` and a
`FaultTarget`.
"""

from __future__ import annotations

from emulator.cell import AXES, Cell
from protocols.device_telemetry import (
    DeviceFaults,
    DeviceTelemetry,
    DriveTopics,
    MechanicsTopics,
    PlcTopics,
    Topics,
    alarm_text,
)

__all__ = ["CellFaults", "CellTelemetry", "alarm_text"]


class CellTelemetry(DeviceTelemetry):
    """Topic (under palletizer/<cell>/) → payload for the whole cell, sampled on demand."""

    def __init__(self, cell: Cell) -> None:
        parts: list[Topics] = [PlcTopics(cell, lambda: cell.powered)]
        parts += [DriveTopics(a, lambda a=a: cell.drives[a]) for a in AXES]  # type: ignore[misc]
        parts.append(MechanicsTopics(lambda: cell.mechanics))
        super().__init__(cell, parts)
        self.cell = cell


class CellFaults(DeviceFaults):
    """The fault table (protocols/faults.py) applied to the in-process cell."""

    def __init__(self, cell: Cell) -> None:
        super().__init__(
            drives={a: (lambda a=a: cell.drives[a]) for a in AXES},  # type: ignore[misc]
            lines=lambda: cell.line_faults,
            mechanics=lambda: cell.mechanics,
            estop=cell.press_estop,
            power=self._power,
        )
        self.cell = cell

    def _power(self, on: bool) -> None:
        cell = self.cell
        if on and not cell.powered:
            cell.power_on()
        elif not on and cell.powered:
            cell.power_off()
