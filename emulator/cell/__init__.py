"""The cell: the PLC, the pulse unit, the four drives and the robot wired on one clock."""

from emulator.cell.cell import AXES, Cell, default_program

__all__ = ["AXES", "Cell", "default_program"]
