"""The register contract between the HMI and the palletizer PLC program, declared once.

The shipped IL program (`emulator/cell/programs/palletizer.il`) implements it; the HMI client uses
it (with the Modbus address map of `protocols/modbus_map.py`); `docs/register-map.md` is checked
against it by a test. The paper fixes part of it: x target D101-D100, x frequency D201-D200,
move direction flag M100, home direction flag M200 (section 3).

Handshake: the HMI sets a command bit; the program clears it in the scan it accepts it, so a
command bit that stays ON means the PLC has not seen it yet (or is not in RUN).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from cellspec.devices import DeviceRef, parse_device
from cellspec.hardware import FX3U_FREQ_MAX_HZ, FX3U_FREQ_MIN_HZ, FX3U_POSITION_LIMIT_PLS

AXES = ("x", "y", "z", "w")


class Direction(Enum):
    HMI_TO_PLC = "HMI → PLC"
    PLC_TO_HMI = "PLC → HMI"
    BOTH = "PLC ⇄ HMI"


@dataclass(frozen=True, slots=True)
class Entry:
    name: str
    device: str  # Mitsubishi spelling; a 32-bit entry names its low word
    direction: Direction
    meaning: str
    units: str = ""
    words: int = 1  # 2 for a 32-bit value (low word first)

    @property
    def ref(self) -> DeviceRef:
        return parse_device(self.device)


_W = Direction.HMI_TO_PLC
_R = Direction.PLC_TO_HMI
_B = Direction.BOTH

COMMANDS = (
    Entry("cmd_home", "M10", _W, "home all axes (x: DPLSY to the rear limit, then DSZR)"),
    Entry("cmd_move", "M11", _W, "linked absolute move of all four axes to the targets"),
    Entry("cmd_grip", "M12", _W, "close the gripper"),
    Entry("cmd_release", "M13", _W, "open the gripper; counts a placed box if one was held"),
    Entry("cmd_reset", "M14", _W, "reset alarms (PLC and drives) once their cause is gone"),
    Entry("cmd_estop", "M15", _W, "software emergency stop (held until reset)"),
    Entry("cmd_stop", "M16", _W, "stop the current move or homing, decelerating"),
)

STATUS = (
    Entry(
        "st_homed",
        "M20",
        _R,
        "every current value is at its origin: set when a homing ends, cleared when one starts "
        "and by a power cut, a drive alarm or the emergency stop",
    ),
    Entry("st_homing", "M21", _R, "homing in progress"),
    Entry("st_moving", "M22", _R, "linked move in progress"),
    Entry(
        "st_move_done",
        "M23",
        _R,
        "the last cmd_move finished: every commanded axis at its target and every drive INP "
        "(cleared when a cmd_move is taken, refused or not, and when a homing starts)",
    ),
    Entry("st_in_position", "M24", _R, "all four drives report INP"),
    Entry("st_gripped", "M25", _R, "gripper closed (sensor)"),
    Entry("st_alarm", "M26", _R, "a D30 bit is set (a fault or a refusal); see alarm_code"),
    Entry("st_estop", "M27", _R, "emergency stop active"),
    Entry("st_servo_ready", "M28", _R, "all four drives report RD"),
    Entry("status_bits", "D20", _R, "M10-M41 packed, bit n = M(10 + n)", "bits", 2),
    Entry("alarm_code", "D30", _R, "alarm bits, see ALARM_BITS", "bits"),
    Entry(
        "boxes_placed",
        "D500",
        _B,
        "boxes released while held: the PLC counts (+1 per release), the HMI zeroes it at job "
        "start (latched across a power cut)",
        "boxes",
    ),
    Entry("boxes_placed_view", "D40", _R, "copy of D500 inside the poll block", "boxes"),
    Entry(
        "job_active",
        "M500",
        _B,
        "a job is running: the HMI sets it when a job starts and clears it when the job has "
        "placed its last box (latched, so an interrupted job stays visible)",
    ),
    Entry("job_active_view", "M29", _R, "copy of M500 inside the status bits"),
)

# The controller lease: one controller commands at a time (docs/register-map.md, "Controller
# lease"). The HMI writes lease_request_id and lease_request_op in one request; the program
# answers in its next scan and clears both. A lease not renewed for LEASE_TIMEOUT_S is free.
LEASE = (
    Entry("lease_owner", "D50", _R, "id of the controller holding the lease, 0 = free"),
    Entry("lease_age", "D51", _R, "time since the owner's last heartbeat (0 while free)", "0.1 s"),
    Entry("lease_request_id", "D52", _W, "the requesting controller's id, 1-65535"),
    Entry(
        "lease_request_op",
        "D53",
        _W,
        "1 take or renew (the heartbeat; granted if free or already the requester's), "
        "2 take over (granted whoever holds it), 3 release (by the owner)",
    ),
    Entry(
        "command_from",
        "D54",
        _W,
        "id of the controller whose command bit follows (written just before it; the PLC "
        "clears it when it takes a command)",
    ),
)
LEASE_TAKE, LEASE_TAKE_OVER, LEASE_RELEASE = 1, 2, 3
LEASE_REFUSAL_BIT = 15  # D30: a command refused because another controller holds the lease
# The program's expiry timer (palletizer.il, T12 K30) and what the HMI sends: a heartbeat
# when lease_age (the PLC's own clock) or its own clock reach LEASE_HEARTBEAT_S leaves six
# chances before the lease expires (R, our choice). A lease older than LEASE_STALE_S has lost
# its heartbeat: a new controller waits for it to expire instead of giving up.
LEASE_TIMEOUT_S = 3.0
LEASE_HEARTBEAT_S = 0.5
LEASE_STALE_S = 1.0
# Commands a non-owner may always send: stopping must work whoever holds the lease.
UNLEASED_COMMANDS = ("cmd_estop", "cmd_stop")

# Homing or a move without progress (no current value changed) for WATCHDOG_S: alarm bit 12
# or 13, motion stopped (palletizer.il, T10/T11 K20; the bound is explained there).
WATCHDOG_S = 2.0

# The program's own state: devices it keeps for itself, not part of the contract. A client
# that writes them causes a fault (cmd_reset then cmd_home recovers, after any writes).
PROGRAM_OWN = (("M", 460, 499), ("D", 150, 199))


def _per_axis(
    name: str, first_d: int, direction: Direction, meaning: str, units: str
) -> tuple[Entry, ...]:
    """One 32-bit entry per axis, x y z w, in consecutive D pairs from D`first_d`."""
    return tuple(
        Entry(f"{name}_{a}", f"D{first_d + 2 * i}", direction, f"{a} {meaning}", units, 2)
        for i, a in enumerate(AXES)
    )


TARGETS = _per_axis("target", 100, _W, "absolute target", "pls")
FREQUENCIES = _per_axis("freq", 200, _W, "pulse frequency (0 = no move)", "Hz")
POSITIONS = _per_axis("position", 110, _R, "current value (pulse coordinate)", "pls")

# Bits of alarm_code (D30), mirrored from M30-M45 by the program.
ALARM_BITS: dict[int, str] = {
    0: "x drive alarm",
    1: "y drive alarm",
    2: "z drive alarm",
    3: "w drive alarm",
    4: "limit switch hit outside homing",
    5: "move refused: not homed",
    6: "emergency stop",
    7: "positioning instruction ended abnormally",
    8: "FX2N-1PG error",
    9: "command refused: homing or a move is running, or an axis is still stopping",
    10: "move refused: an axis with frequency 0 is not at its target",
    11: "move refused: a target or a frequency outside the accepted range",
    12: f"homing watchdog: no axis made progress for {WATCHDOG_S:g} s",
    13: f"move watchdog: no axis made progress for {WATCHDOG_S:g} s",
    14: "a current value (D8340, D8350, D8360) was written while its output was idle",
    15: "command refused: another controller holds the lease (see lease_owner)",
}
# The faults: these bits stop motion (the axes decelerate, homing ends). The other bits are
# refusals, information only: the command was not taken, whatever was running goes on.
STOPS_MOTION: tuple[int, ...] = (0, 1, 2, 3, 4, 6, 7, 8, 12, 13, 14)
STOPS_MOTION_MASK = sum(1 << bit for bit in STOPS_MOTION)

# What the program accepts in a move (the FX3U's DDRVA and the FX2N-1PG take the same ranges,
# docs/hardware.md#positioning-instructions, named once in cellspec/hardware.py): a target within
# +-TARGET_LIMIT_PLS, and per axis a frequency of 0 (the axis stays, and must already be at its
# target) or FREQ_MIN_HZ-FREQ_MAX_HZ. Anything else: bit 10 or 11, and nothing moves.
TARGET_LIMIT_PLS = FX3U_POSITION_LIMIT_PLS
FREQ_MIN_HZ = FX3U_FREQ_MIN_HZ
FREQ_MAX_HZ = FX3U_FREQ_MAX_HZ


@dataclass(frozen=True, slots=True)
class Recovery:
    """How an alarm bit goes away: what the client does, and whether homing is needed after."""

    bits: tuple[int, ...]
    cleared_by: str
    needs_homing: bool


# One row per kind of alarm; tests/emulator/cell/test_recovery.py runs each row.
RECOVERY: tuple[Recovery, ...] = (
    Recovery(
        (0, 1, 2, 3),
        "remove the cause (e.g. the blocked axis), cmd_reset (pulses the drives' RES), "
        "then cmd_home: the drive dropped its droop, the reference is lost (st_homed OFF)",
        True,
    ),
    Recovery(
        (4,),
        "cmd_home: it runs off the switch and clears the bit. The switch is also the drive's "
        "stroke end, which drops the droop (st_homed OFF); the axis stands on the switch, so "
        "cmd_reset alone leaves the bit set while it is ON",
        True,
    ),
    Recovery(
        (6,),
        "release the emergency stop, cmd_reset, then cmd_home (st_homed OFF)",
        True,
    ),
    Recovery(
        (7,),
        "cmd_reset or cmd_home; after a failed homing (st_homed OFF) home again",
        False,
    ),
    Recovery(
        (8,), "cmd_reset (also resets the 1PG, BFM#25 b0); the current values stay valid", False
    ),
    Recovery(
        (12, 14),
        "cmd_reset, then cmd_home (st_homed OFF: the homing did not end, or the current value "
        "no longer says where the axis is)",
        True,
    ),
    Recovery(
        (13,),
        "cmd_reset; the current values stay valid (they count the pulses the PLC sent)",
        False,
    ),
    Recovery(
        (5, 9, 10, 11, 15),
        "the next accepted cmd_move or cmd_home, or cmd_reset; nothing stopped",
        False,
    ),
)

# The HMI polls one block, D20-D117: status bits, alarm code, targets and current values.
POLL_FIRST = 20
POLL_COUNT = 118 - POLL_FIRST
STATUS_BITS_FIRST_M = 10

ENTRIES = COMMANDS + STATUS + LEASE + TARGETS + FREQUENCIES + POSITIONS
BY_NAME = {e.name: e for e in ENTRIES}
# name -> device index (M n or the low word D n), parsed once for the callers' hot paths
INDEX = {e.name: e.ref.index for e in ENTRIES}


def describe_alarm(code: int) -> list[str]:
    """The meanings of the bits set in an alarm_code value ("bit n" for a bit this contract does
    not name: a program with more alarms, e.g. palletizer_plc_kinematics.il's bit 15)."""
    return [ALARM_BITS.get(bit, f"bit {bit}") for bit in range(16) if code & (1 << bit)]
