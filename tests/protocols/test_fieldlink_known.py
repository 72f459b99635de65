"""The master's rules for answers it knows before they come (protocols/fieldlink_known.py),
checked against the real devices: the in-process cell homes every axis, stands, closes and
opens the gripper, and at every interval the rules call known, the device's answer (for a
drive its whole state) is the one it gave before."""

from __future__ import annotations

from typing import Any

from emulator.cell import Cell
from emulator.cell.field import DriveStation
from emulator.signals import LineSignal
from protocols.contract import INDEX
from protocols.fieldlink_known import KnownAnswers


class Checked(DriveStation):
    """A drive station that checks every interval the rules call known."""

    __slots__ = ("k", "known", "tally")

    def __init__(self, st: DriveStation, k: int, known: KnownAnswers, tally: list[int]) -> None:
        super().__init__(st.drive)
        self.k, self.known, self.tally = k, known, tally

    def interval(self, dt_ns: int, terminals: Any, pp: LineSignal, np: LineSignal) -> None:
        d = self.drive
        if not self.known.drive(self.k, dt_ns, terminals, pp, np):
            super().interval(dt_ns, terminals, pp, np)
        else:
            before = (d.snapshot(), d.outputs(), d.position_enc)
            super().interval(dt_ns, terminals, pp, np)
            assert (d.snapshot(), d.outputs(), d.position_enc) == before
            self.tally[0] += 1
        self.known.rest[self.k] = d.at_rest()  # as its DriveState says


def test_an_answer_the_rules_call_known_is_the_last_one_again() -> None:
    cell = Cell()
    known = KnownAnswers()
    drives, mech = [0], [0]
    cell._stations = [Checked(st, k, known, drives) for k, st in enumerate(cell._stations)]
    robot, mechanics = cell.robot, cell.mechanics
    step = mechanics.interval

    def checked(now_ns: int, dt_ns: int, shafts: tuple[int, int, int, int], grip: bool) -> None:
        was = known.mechanics(shafts, grip, robot.gripper_closed)
        before = (robot.switch_states, robot.gripper_closed, len(mechanics.placements))
        step(now_ns, dt_ns, shafts, grip)
        if was:
            after = (robot.switch_states, robot.gripper_closed, len(mechanics.placements))
            assert after == before
            mech[0] += 1
        known.bands = robot.switch_bands()  # as its MechState says

    mechanics.interval = checked  # type: ignore[method-assign]
    m = cell.memory.m
    m[INDEX["cmd_home"]] = 1
    for _ in range(40):  # homing (about 21 s from the default start), then standing still
        cell.step(1_000)
        if m[INDEX["st_homed"]]:
            break
    assert m[INDEX["st_homed"]]
    cell.step(2_000)
    for command in ("cmd_grip", "cmd_release"):
        m[INDEX[command]] = 1
        cell.step(1_000)
    assert not robot.gripper_closed and len(mechanics.placements) == 1
    # the rules are not vacuous: most intervals of a homing and a stand are known
    assert drives[0] > cell.scans and mech[0] > cell.scans // 2
