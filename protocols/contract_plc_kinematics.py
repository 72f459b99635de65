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
ALARM_OPERATION_ERROR_BIT = 11  # M41, palletizer.il's "out of range" refusal: it stops nothing
ALARM_OPERATION_ERROR = Entry(
    "alarm_operation_error",
    "M41",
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
BOX_NUMBER = Entry(
    "box_number", "D630", _W, "box n of eq. 1 (1-based); during a cycle, the cycle's box", "box"
)
POINT_INDEX = Entry("point_index", "D631", _W, "0..5 = P, P1, P2, Q2, Q1, Q", "")


_R = Direction.PLC_TO_HMI
CMD_PLACE_BOX = Entry(
    "cmd_place_box",
    "M610",
    _W,
    "run box box_number's whole point-set path: the ten segments of hmi.path.SEGMENTS as "
    "cmd_move_point moves, closing the gripper at P2 and opening it at Q (the box is counted)",
)
CYCLE_RESULTS = {
    0: "no cycle since power-on",
    1: "running",
    2: "done: the box is placed",
    3: "stopped: a stop command, a fault or a refused move (alarm_code says which)",
    4: "stopped: the gripper sensor did not answer within 5 s",
}
CYCLE = (
    Entry("cycle_segment", "D632", _R, "segment of the running (or last) cycle, 1-10", ""),
    Entry("cycle_result", "D633", _R, "see CYCLE_RESULTS", ""),
    Entry("cycle_box", "D634", _R, "box_number as it was when the cycle started", "box"),
    Entry(
        "cycles_started", "D635", _R, "counts cycle starts (16-bit, wraps): wait for a change", ""
    ),
)
CYCLE_RUNNING, CYCLE_DONE, CYCLE_STOPPED = 1, 2, 3

ENTRIES = (
    CMD_MOVE_POINT,
    ALARM_OPERATION_ERROR,
    *TAUGHT,
    *PATTERN,
    BOX_NUMBER,
    POINT_INDEX,
    CMD_PLACE_BOX,
    *CYCLE,
)
FLOAT_ENTRIES = frozenset({"pallet_lx", "pallet_ly", "pallet_lz"})
BY_NAME = {e.name: e for e in ENTRIES}
INDEX = {e.name: e.ref.index for e in ENTRIES}
