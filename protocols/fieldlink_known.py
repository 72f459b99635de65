"""Answers the field link's master knows before they come, so it need not wait for them.

A field device's answer to an interval can only repeat its last one when the interval can
change nothing in it:
- a drive that said it is servo-locked at rest (DriveState `rest`, `MRJ4A.at_rest`), given an
  interval with no pulse, the same rest levels, terminals and length as the interval before:
  `MRJ4A.advance` returns at once, `DriveStation.interval` does not touch its terminals;
- the mechanics, when every shaft the interval leaves stays inside the band it reported
  (MechState `bands`, `Robot.switch_bands`: no switch point inside) and the gripper command
  equals the gripper sensor (`MechanicsStation.interval`: the gripper then does nothing).
The rules hold from the device's last answer on as long as every interval since was such an
interval (each leaves the device as it was), which is how the master uses them; a change made
inside a field service between intervals (a fault injected there) shows in a later answer.
"""

from __future__ import annotations

from emulator.signals import LineSignal

Bands = tuple[tuple[int, int], ...]
_NONE: Bands = ((0, 0),) * 4  # no band: nothing is known


class KnownAnswers:
    """The master's bookkeeping for the rules above, per drive (x, y, z, w) and the mechanics."""

    __slots__ = ("bands", "rest", "sent")

    def __init__(self) -> None:
        self.rest = [False, False, False, False]  # each drive's last `rest`
        self.sent: list[object] = [None, None, None, None]  # what drive k was last sent
        self.bands: Bands = _NONE

    def drive(self, k: int, dt_ns: int, terminals: object, pp: LineSignal, np: LineSignal) -> bool:
        """Whether drive k's answer to this interval is known (and note what it was sent)."""
        key = (dt_ns, terminals, pp.level, np.level)
        known = self.rest[k] and not pp.pulses and not np.pulses and key == self.sent[k]
        self.sent[k] = key
        return known

    def mechanics(
        self, shafts: tuple[int, int, int, int], grip: bool, gripper_closed: bool
    ) -> bool:
        """Whether the mechanics' answer to an interval leaving the shafts there is known."""
        b = self.bands
        return (
            grip == gripper_closed
            and b[0][0] <= shafts[0] < b[0][1]
            and b[1][0] <= shafts[1] < b[1][1]
            and b[2][0] <= shafts[2] < b[2][1]
            and b[3][0] <= shafts[3] < b[3][1]
        )

    def forget(self, k: int | None) -> None:
        """Drive k (None: the mechanics) is gone: nothing known of it until it answers."""
        if k is None:
            self.bands = _NONE
        else:
            self.rest[k] = False
            self.sent[k] = None
