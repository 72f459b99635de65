"""The master's rules for answers it knows before they come (protocols/fieldlink_known.py),
checked against the real devices: the in-process cell homes every axis and runs a one-box
job with the HMI's job runner (moves, grip, release, standing), and at every interval the
rules call known, the device's answer is what the rule says: for a drive at rest its whole
state unchanged; for a drive under its promise the promised outputs and a shaft inside the
promised range; for the mechanics its switches, gripper and placements unchanged (the shafts
of promised drives taken only as their ranges; the gripper timing its command, within its
promise)."""

from __future__ import annotations

from typing import Any

from cellspec.loader import load_cell
from emulator.cell import Cell
from emulator.cell.field import DriveStation
from emulator.signals import LineSignal
from protocols.fieldlink_known import PROMISED, REST, UNKNOWN, KnownAnswers
from tests.helpers.services import play_job


class Checked(DriveStation):
    """A drive station that checks every interval the rules call known, and answers the
    rules as its DriveState would (the answer to the last interval sent)."""

    __slots__ = ("k", "known", "promised", "range", "seq", "tally")

    def __init__(self, st: DriveStation, k: int, known: KnownAnswers, tally: list[int]) -> None:
        super().__init__(st.drive)
        self.k, self.known, self.tally = k, known, tally
        self.seq = 0
        self.promised: tuple[bool, ...] = ()
        self.range: tuple[int, int] = (0, 0)  # where the mechanics may take the shaft to be

    def interval(self, dt_ns: int, terminals: Any, pp: LineSignal, np: LineSignal) -> None:
        d, k, known = self.drive, self.k, self.known
        self.seq += 1
        how = known.drive(k, self.seq, dt_ns, terminals, pp, np)
        before = (d.snapshot(), d.outputs(), d.position_enc) if how == REST else None
        super().interval(dt_ns, terminals, pp, np)
        pos = d.position_enc
        self.range = (pos, pos)
        if how == REST:
            assert (d.snapshot(), d.outputs(), pos) == before
        elif how == PROMISED:
            assert d.outputs() == self.promised
            self.range = known.shaft_range(k, self.seq)
            assert self.range[0] <= pos <= self.range[1]
        self.tally[how] += 1
        assert known.answer(k, self.seq, d.outputs(), pos, d.at_rest(), d.promise())
        self.promised = d.outputs()


def test_an_answer_the_rules_call_known_is_what_the_rule_says() -> None:
    desc = load_cell()
    cell = Cell(desc)
    known = KnownAnswers()
    drives, mech = [0, 0, 0], [0, 0, 0]  # intervals: unknown, at rest, promised
    stations = [Checked(st, k, known, drives) for k, st in enumerate(cell._stations)]
    cell._stations = stations  # type: ignore[assignment]
    robot, mechanics = cell.robot, cell.mechanics
    step = mechanics.interval

    seq = [0]

    def checked(now_ns: int, dt_ns: int, shafts: tuple[int, int, int, int], grip: bool) -> None:
        seq[0] += 1
        lo = tuple(st.range[0] for st in stations)
        hi = tuple(st.range[1] for st in stations)
        how = known.mechanics(seq[0], dt_ns, lo, hi, grip, robot.gripper_closed)  # type: ignore[arg-type]
        before = (robot.switch_states, robot.gripper_closed, len(mechanics.placements))
        step(now_ns, dt_ns, shafts, grip)
        if how != UNKNOWN:
            after = (robot.switch_states, robot.gripper_closed, len(mechanics.placements))
            assert after == before
        mech[how] += 1
        known.bands = robot.switch_bands()  # as its MechState says
        known.mech_promise(seq[0], dt_ns, grip, mechanics.gripper_quiet())

    mechanics.interval = checked  # type: ignore[method-assign]
    play_job(cell, desc, 1)
    assert len(mechanics.placements) == 1
    # the rules are not vacuous: most drive intervals of the job are known, a good part of
    # them by a promise; nearly every mechanics interval, the gripper's timing by its promise
    unknown, rest, promised = drives
    assert rest + promised > 10 * unknown and promised > cell.scans // 2
    assert mech[UNKNOWN] < cell.scans // 25 and mech[PROMISED] > 2 * 100  # 2 × 150 ms
    print(f"drive intervals: {drives} (unknown, at rest, promised); mechanics: {mech}")
