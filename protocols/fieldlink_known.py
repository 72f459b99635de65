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

A moving drive's answer is not the last one again (its shaft moves), but what the PLC reads
of it can be known: its promise (DriveState quiet, cap, lo, hi; `MRJ4A.promise`) says that
for `quiet` further intervals with its answer's length, levels and terminals and at most `cap`
pulses per line, its outputs stay those and its shaft inside [lo, hi]. The
master takes a promise only from the answer to the last interval it sent that drive (nothing
sent after it), so the promise's conditions are checked on every interval it covers; the
mechanics' answer is then known when every shaft's range lies inside its band. While the
gripper times a command (its sensor follows after the close time), the mechanics promises too
(MechState quiet): that many more intervals of that length and command leave its answer as it
is.
"""

from __future__ import annotations

from emulator.signals import LineSignal

Bands = tuple[tuple[int, int], ...]
_NONE: Bands = ((0, 0),) * 4  # no band: nothing is known
UNKNOWN, REST, PROMISED = 0, 1, 2
"""KnownAnswers.drive: not known; the last answer again (at rest); outputs known (promise)."""


class KnownAnswers:
    """The master's bookkeeping for the rules above, per drive (x, y, z, w) and the mechanics."""

    __slots__ = (
        "bands", "cap", "covered", "exact", "from_seq", "hi", "last_sent", "lo", "mech_key",
        "mech_until", "outputs", "promise_key", "rest", "sent", "start", "step", "until",
    )  # fmt: skip

    def __init__(self) -> None:
        self.rest = [False, False, False, False]  # each drive's last `rest`
        self.sent: list[object] = [None, None, None, None]  # what drive k was last sent
        self.bands: Bands = _NONE
        self.until = [0, 0, 0, 0]  # each drive's promise covers intervals up to this seq
        self.cap = [0, 0, 0, 0]
        self.lo = [0, 0, 0, 0]  # and its shaft's range meanwhile
        self.hi = [0, 0, 0, 0]
        self.start = [0, 0, 0, 0]  # the shaft where the promise was made, its interval and
        self.from_seq = [0, 0, 0, 0]  # the most it moves per interval (enc, signed)
        self.step = [0, 0, 0, 0]
        self.promise_key: list[object] = [None, None, None, None]
        self.outputs: list[object] = [None, None, None, None]  # the outputs it promised
        self.covered = [0, 0, 0, 0]  # the last interval sent on that promise
        self.last_sent = [0, 0, 0, 0]  # the last interval drive k was sent
        # whether drive k's last answer is to its last interval (False while answers to
        # promised intervals are owed: its shaft is then known only by its range)
        self.exact = [True, True, True, True]
        self.mech_until = 0  # the gripper's promise: up to this seq, for intervals like
        self.mech_key: object = None  # (dt_ns, grip)

    def drive(
        self, k: int, seq: int, dt_ns: int, terminals: object, pp: LineSignal, np: LineSignal
    ) -> int:
        """Whether drive k's answer to interval seq is known: UNKNOWN, REST (the last answer
        again) or PROMISED (its outputs; its shaft in [lo, hi]); notes what it was sent."""
        key = (dt_ns, terminals, pp.level, np.level)
        before = self.sent[k]
        self.sent[k] = key
        self.last_sent[k] = seq
        if self.rest[k] and not pp.pulses and not np.pulses and key == before:
            return REST
        cap = self.cap[k]
        if (
            seq <= self.until[k]
            and key == self.promise_key[k]
            and pp.pulses <= cap
            and np.pulses <= cap
        ):  # (a zero stop too: no Z phase is met inside the promise, OP stays OFF)
            self.exact[k] = False
            self.covered[k] = seq
            return PROMISED
        self.until[k] = 0  # broken: the next promise comes with this interval's answer
        return UNKNOWN

    def answer(
        self,
        k: int,
        seq: int,
        outputs: object,
        position: int,
        rest: bool,
        promise: tuple[int, int, int, int, int],
    ) -> bool:
        """Drive k's answer to interval seq (its DriveState: outputs, shaft, rest and promise
        (quiet, cap, lo, hi, step)), in order; False if it breaks the promise the interval was
        sent on (the promise then ends). The rules take it from here only if it is the answer
        to the last interval sent (or a join report, seq 0)."""
        held = True
        if self.from_seq[k] < seq <= self.covered[k]:
            lo, hi = self.shaft_range(k, seq)
            if outputs != self.outputs[k] or not lo <= position <= hi:
                held = False
                self.until[k] = 0
        if seq == self.last_sent[k] or not seq:
            self.rest[k] = rest
            self.promise(k, seq, outputs, position, *promise)
        elif not rest:
            self.rest[k] = False  # (never wrong to wait)
        return held

    def promise(
        self,
        k: int,
        seq: int,
        outputs: object,
        position: int,
        quiet: int,
        cap: int,
        lo: int,
        hi: int,
        step: int,
    ) -> None:
        """Drive k's promise, from its answer to interval seq (the last interval it was sent),
        made with these outputs and its shaft at `position`."""
        self.exact[k] = True
        self.outputs[k] = outputs
        self.covered[k] = seq
        self.until[k] = seq + quiet
        self.cap[k] = cap
        self.lo[k] = lo
        self.hi[k] = hi
        self.start[k] = position
        self.from_seq[k] = seq
        self.step[k] = step
        self.promise_key[k] = self.sent[k]

    def shaft_range(self, k: int, seq: int) -> tuple[int, int]:
        """Where drive k's shaft can be after interval seq, under its promise."""
        reach = self.start[k] + (seq - self.from_seq[k]) * self.step[k]
        if self.step[k] >= 0:
            return self.lo[k], min(self.hi[k], reach + 1)
        return max(self.lo[k], reach - 1), self.hi[k]

    def mechanics_at(
        self, seq: int, dt_ns: int, shafts: tuple[int, int, int, int], grip: bool, closed: bool
    ) -> int:
        """mechanics() for interval seq, each shaft where its drive's last answer put it or,
        while that drive is owed answers to promised intervals, anywhere in its range."""
        exact = self.exact
        if all(exact):
            return self.mechanics(seq, dt_ns, shafts, shafts, grip, closed)
        span = [(shafts[k], shafts[k]) if exact[k] else self.shaft_range(k, seq) for k in range(4)]
        lo = (span[0][0], span[1][0], span[2][0], span[3][0])
        hi = (span[0][1], span[1][1], span[2][1], span[3][1])
        return self.mechanics(seq, dt_ns, lo, hi, grip, closed)

    def mechanics(
        self,
        seq: int,
        dt_ns: int,
        lo: tuple[int, int, int, int],
        hi: tuple[int, int, int, int],
        grip: bool,
        gripper_closed: bool,
    ) -> int:
        """Whether the mechanics' answer to interval seq, every shaft k somewhere in
        [lo[k], hi[k]] (lo is hi where the shaft is known), is the last one again: REST (and
        the interval does nothing but set the shafts: the gripper idle), PROMISED (the
        gripper times its command, within its promise) or UNKNOWN."""
        b = self.bands
        if not (
            b[0][0] <= lo[0] and hi[0] < b[0][1] and b[1][0] <= lo[1] and hi[1] < b[1][1]
            and b[2][0] <= lo[2] and hi[2] < b[2][1] and b[3][0] <= lo[3] and hi[3] < b[3][1]
        ):  # fmt: skip
            return UNKNOWN
        if grip == gripper_closed:
            return REST
        if seq <= self.mech_until and (dt_ns, grip) == self.mech_key:
            return PROMISED
        return UNKNOWN

    def mech_promise(self, seq: int, dt_ns: int, grip: bool, quiet: int) -> None:
        """The mechanics' gripper promise, from its answer to interval seq (dt_ns, grip), the
        last interval it was sent."""
        self.mech_until = seq + quiet
        self.mech_key = (dt_ns, grip)

    def forget(self, k: int | None) -> None:
        """Drive k (None: the mechanics) is gone: nothing known of it until it answers."""
        if k is None:
            self.bands = _NONE
            self.mech_until = 0
        else:
            self.rest[k] = False
            self.sent[k] = None
            self.until[k] = 0
            self.covered[k] = self.from_seq[k]
            self.exact[k] = True  # a dead drive's shaft stays where it was last reported
