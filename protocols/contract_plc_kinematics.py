"""The extra registers of `palletizer_plc_kinematics.il`, the paper's own architecture: the HMI
writes only the taught points, the pallet pattern and the box number (and which point of the
box's path to go to); the PLC computes eq. 1, the pulse targets (eqs. 2-9) and the linked
frequencies (eqs. 17-18) in single-precision float and runs the move of `protocols.contract`.

Everything of `protocols.contract` stays as it is; this adds a command bit, an alarm bit and
D600-D631 (unused by `palletizer.il`). Floats are FX3U singles: IEEE-754 binary32 in two
registers, low word first.
"""

from __future__ import annotations

from protocols.contract import AXES, Direction, Entry

_W = Direction.HMI_TO_PLC

POINTS = ("P", "P1", "P2", "Q2", "Q1", "Q")  # point_index 0..5 (hmi.path.POINT_NAMES)

CMD_MOVE_POINT = Entry(
    "cmd_move_point",
    "M18",
    _W,
    "compute the pulses of point point_index of box box_number and their linked frequencies "
    "from the current values, then move there (as cmd_move)",
)
ALARM_OPERATION_ERROR_BIT = 10  # M40 -> alarm_code bit 10
ALARM_OPERATION_ERROR = Entry(
    "alarm_operation_error",
    "M40",
    Direction.PLC_TO_HMI,
    "point refused: an operation error M8067 (e.g. unreachable) or a box outside the pattern",
)


def _taught(point: str, first_d: int) -> tuple[Entry, ...]:
    return tuple(
        Entry(f"teach_{point}_{a}", f"D{first_d + 2 * i}", _W, f"taught {point} {a}", "pls", 2)
        for i, a in enumerate(AXES[:3])
    )


TAUGHT = _taught("start", 600) + _taught("pick", 606) + _taught("place_first", 612)
PATTERN = (
    Entry("pallet_rows", "D620", _W, "boxes along y", "boxes"),
    Entry("pallet_columns", "D621", _W, "boxes along x", "boxes"),
    Entry("pallet_layers", "D622", _W, "boxes along z", "boxes"),
    Entry("pallet_lx", "D624", _W, "x pitch (float)", "mm", 2),
    Entry("pallet_ly", "D626", _W, "y pitch (float)", "mm", 2),
    Entry("pallet_lz", "D628", _W, "z pitch (float)", "mm", 2),
)
BOX_NUMBER = Entry("box_number", "D630", _W, "box n of eq. 1 (1-based)", "box")
POINT_INDEX = Entry("point_index", "D631", _W, "0..5 = P, P1, P2, Q2, Q1, Q", "")

ENTRIES = (CMD_MOVE_POINT, ALARM_OPERATION_ERROR, *TAUGHT, *PATTERN, BOX_NUMBER, POINT_INDEX)
FLOAT_ENTRIES = frozenset({"pallet_lx", "pallet_ly", "pallet_lz"})
BY_NAME = {e.name: e for e in ENTRIES}
INDEX = {e.name: e.ref.index for e in ENTRIES}
