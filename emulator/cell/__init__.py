"""The cell: the PLC, the pulse unit, the four drives and the robot wired on one clock."""

from emulator.cell.cell import Cell, default_program
from emulator.mechanics.robot import AXES

__all__ = ["AXES", "Cell", "default_program"]
