"""DSZR's three starting cases (and a start on the limit switch) on a tiny in-test axis.

The axis is an integer position moved by Y000's pulses in the direction the program's
direction output shows (the program copies the direction operand, as the paper's M200 ->
Y010). DOG (X000) is ON for positions in [100500, 101500]; the zero signal (X001) is ON for
positions p with p % 1000 < 3 (a 3-pulse-wide mark every 1000 pulses); the reverse limit
(M8344, set by the "program") is ON at p <= 0 and the forward limit (M8343) at p >= 400000.
Return speed 20 kHz, creep 1 kHz, slope 1e6 Hz/s (defaults): the deceleration 20 -> 1 kHz
takes 19 ms and covers 199.5 pulses, so creep is reached well inside the DOG.

The stop is at the first zero signal after the DOG's rear end (R,
docs/hardware.md#positioning-instructions): moving toward the origin (decreasing p) the rear
end is 100500 and the first mark past it is first seen at p = 100002; the stop takes effect
at the next interval, so the axis ends at 100002 or one creep pulse (1 kHz * 1 ms) past it:
outside the DOG.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from cellspec.devices import parse_device
from emulator.plc.devices import DeviceMemory
from emulator.plc.ports import PositioningRequest, PositioningResult
from emulator.plc.positioning.outputs import PulseOutputs
from emulator.signals import ZERO_STOP, ZERO_STOP_CLEAR

MS = 1_000_000
DOG = (100_500, 101_500)
REQ = PositioningRequest("DSZR", 0, dog=parse_device("X000"), zero=parse_device("X001"))
HOME = 100_002  # the first zero mark past the DOG's rear end (100500), moving down
FAST_PLS_PER_MS = 20  # 20 kHz zero-return speed over a 1 ms interval


@dataclass
class Axis:
    position: int
    dog: tuple[int, int] = DOG
    dog_wire_inverted: bool = False  # the DOG contact opens on the cam (X000 OFF inside)
    direction_line: bool = False  # Y010, copied from the direction operand each scan
    speeds: list[int] = field(default_factory=list)  # signed pulses per interval
    directions: list[bool] = field(default_factory=list)
    lowest: int = 10**9
    zero_edges: list[int] = field(default_factory=list)
    _zero_prev: bool = False

    def inputs(self, mem: DeviceMemory) -> None:
        p = self.position
        mem.x[0] = (self.dog[0] <= p <= self.dog[1]) != self.dog_wire_inverted
        zero = p % 1000 < 3
        if zero and not self._zero_prev:
            self.zero_edges.append(p)
        self._zero_prev = zero
        mem.x[1] = 1 if zero else 0
        mem.m[8344] = 1 if p <= 0 else 0
        mem.m[8343] = 1 if p >= 400_000 else 0


def _setup(position: int) -> tuple[DeviceMemory, PulseOutputs, Axis]:
    mem = DeviceMemory()
    po = PulseOutputs(mem)
    po.init_defaults()
    mem.set_s32("D", 8346, 20_000)  # zero-return speed
    mem.set_s32("D", 8340, 12_345)  # whatever the current value was before homing
    return mem, po, Axis(position)


def _home(mem: DeviceMemory, po: PulseOutputs, axis: Axis, scans: int) -> PositioningResult:
    cv_start, p_start = po.current_value(0), axis.position
    for _ in range(scans):
        axis.inputs(mem)
        result = po.execute(1, REQ, True)
        if result.complete or result.abnormal:
            return result
        if result.direction is not None:
            if not axis.directions or axis.directions[-1] != result.direction:
                axis.directions.append(result.direction)
            axis.direction_line = result.direction
        n = po.advance(MS)[0].pulses
        axis.position += n if axis.direction_line else -n
        axis.speeds.append(n if axis.direction_line else -n)
        axis.lowest = min(axis.lowest, axis.position)
        if mem.m[8340]:  # (until the register is cleared at the zero signal)
            # every pulse went the way the direction line said: the register tracks the axis
            assert po.current_value(0) - cv_start == axis.position - p_start
    raise AssertionError("zero return did not end")


def _assert_homed(mem: DeviceMemory, po: PulseOutputs, axis: Axis, mark: int = HOME) -> None:
    assert mark - 1 <= axis.position <= mark  # stop within one scan of the zero edge
    assert not axis.dog[0] <= axis.position <= axis.dog[1]  # outside the DOG
    assert po.current_value(0) == 0 and mem.get_s32("D", 8340) == 0
    assert mem.m[8340] == 0 and mem.m[8348] == 1  # held while the drive contact is ON
    po.execute(1, REQ, False)
    assert mem.m[8348] == 0


def _last_leg(axis: Axis) -> list[int]:
    """The pulses per interval since the last reversal (the normal return)."""
    leg: list[int] = []
    for n in reversed(axis.speeds):
        if n > 0:
            break
        leg.append(-n)
    return leg[::-1]


def _assert_normal_return(axis: Axis) -> None:
    """The return after a DOG search runs at zero-return speed until the DOG's front end, then
    creeps: it reaches 20 pulses per ms, and creeps (at most 1 per ms) from the DOG on."""
    leg = _last_leg(axis)
    assert max(leg) == FAST_PLS_PER_MS
    fast = [k for k, n in enumerate(leg) if n == FAST_PLS_PER_MS]
    creep = leg[fast[-1] + 30 :]  # past the 19 ms deceleration
    assert creep and max(creep) <= 1


def test_case_a_in_front_of_the_dog() -> None:
    mem, po, axis = _setup(300_000)
    result = _home(mem, po, axis, 20_000)
    assert result.complete
    assert axis.directions == [False]
    _assert_homed(mem, po, axis)
    # the zero mark inside the DOG (101002) was passed at creep without a stop
    assert 101_002 in axis.zero_edges and axis.zero_edges[-1] == HOME


def test_case_b_dog_already_on_searches_off_the_dog_first() -> None:
    # docs/hardware.md#positioning-instructions (R): away from the origin at zero-return speed
    # until the DOG is OFF, then a normal return: the same mark as case A
    mem, po, axis = _setup(101_000)
    result = _home(mem, po, axis, 20_000)
    assert result.complete and axis.directions == [True, False]
    first_leg = axis.speeds[: next(k for k, n in enumerate(axis.speeds) if n < 0)]
    assert max(first_leg) == FAST_PLS_PER_MS  # the search runs at zero-return speed
    assert 101_000 + sum(first_leg) > DOG[1]  # ... until past the DOG's far end
    _assert_normal_return(axis)
    _assert_homed(mem, po, axis)


def test_case_c_beyond_the_dog_reverses_at_the_limit() -> None:
    mem, po, axis = _setup(50_000)
    result = _home(mem, po, axis, 100_000)
    assert result.complete
    assert axis.lowest <= 0  # it ran onto the reverse limit
    assert axis.directions == [False, True, False]  # toward, away, toward again
    _assert_normal_return(axis)  # not a creep all the way back (docs/hardware.md, R)
    _assert_homed(mem, po, axis)


def test_start_on_the_origin_side_limit_searches_away_first() -> None:
    mem, po, axis = _setup(-10)  # the reverse limit (M8344) is ON here
    result = _home(mem, po, axis, 100_000)
    assert result.complete
    assert axis.directions == [True, False]  # away past the DOG, then the normal return
    assert axis.lowest == -10  # it never ran further onto the limit
    _assert_normal_return(axis)
    _assert_homed(mem, po, axis)


def test_a_second_return_from_home_comes_back_to_the_same_mark() -> None:
    # home is past the DOG now: a second DSZR is case C (limit, search, normal return)
    mem, po, axis = _setup(300_000)
    assert _home(mem, po, axis, 20_000).complete
    po.execute(1, REQ, False)
    po.advance(MS)
    axis.directions.clear()
    assert _home(mem, po, axis, 100_000).complete
    assert axis.directions == [False, True, False]
    _assert_homed(mem, po, axis)


def test_no_dog_on_the_normal_return_is_an_abnormal_end() -> None:
    # the DOG is seen on the search but not on the way back (a DOG that sticks OFF then)
    mem, po, axis = _setup(50_000)
    for _ in range(100_000):
        axis.inputs(mem)
        if len(axis.directions) == 3:
            mem.x[0] = 0
        result = po.execute(1, REQ, True)
        if result.complete or result.abnormal:
            break
        if result.direction is not None:
            if not axis.directions or axis.directions[-1] != result.direction:
                axis.directions.append(result.direction)
            axis.direction_line = result.direction
        n = po.advance(MS)[0].pulses
        axis.position += n if axis.direction_line else -n
    assert result.abnormal and axis.directions == [False, True, False]
    assert axis.position <= 0  # it met the origin-side limit again


def test_both_limits_is_an_abnormal_end() -> None:
    mem, po, axis = _setup(50_000)
    axis.dog = (10**9, 10**9)  # no DOG anywhere: the escape runs onto the forward limit
    result = _home(mem, po, axis, 100_000)
    assert result.abnormal and not result.complete
    assert axis.position >= 400_000
    for _ in range(100):  # decelerates to a stop
        po.advance(MS)
    assert mem.m[8340] == 0


def test_m8342_returns_forward_and_m8345_reverses_the_dog_logic() -> None:
    mem, po, axis = _setup(150_700)
    mem.m[8342] = 1  # zero return toward increasing current value
    axis.dog = (150_000, 151_200)
    axis.dog_wire_inverted = True  # raw X000 OFF on the cam ...
    mem.m[8345] = 1  # ... logic-reversed, so DOG reads ON there: case B, searching down
    result = _home(mem, po, axis, 20_000)
    assert result.complete and axis.directions == [False, True]
    # up through the DOG: its rear end is 151,200, the next mark is first seen at p = 152000
    assert 152_000 <= axis.position <= 152_001
    assert po.current_value(0) == 0


def test_contact_off_during_zero_return_decelerates_without_complete() -> None:
    mem, po, axis = _setup(300_000)
    _home_partial = [po.execute(1, REQ, True)]
    for _ in range(100):
        axis.inputs(mem)
        po.execute(1, REQ, True)
        po.advance(MS)
    results = []
    for _ in range(40):
        results.append(po.execute(1, REQ, False))
        po.advance(MS)
    assert not any(r.complete or r.abnormal for r in _home_partial + results)
    assert mem.m[8340] == 0 and po.current_value(0) != 0


@pytest.mark.parametrize(
    ("wired", "clear", "reverse", "expected"),
    [
        ("X001", True, False, ZERO_STOP_CLEAR),  # the drive's OP, M8341 ON: stop and clear
        ("X001", False, False, ZERO_STOP),  # M8341 OFF: stop only
        ("X003", True, False, 0),  # another drive's OP: the X image, once a scan
        (None, True, False, 0),  # not wired (a bare PulseOutputs)
        ("X001", True, True, 0),  # M8346: the zero logic reversed, not the OP's rising edge
    ],
)
def test_an_armed_return_stops_at_the_wired_zero_signal_inside_the_interval(
    wired: str | None, clear: bool, reverse: bool, expected: int
) -> None:
    # docs/hardware.md#positioning-instructions: the zero signal is an interrupt input; only
    # once the DOG's rear end is passed (armed) do the lines carry the zero stop
    mem, po, axis = _setup(101_700)
    if wired is not None:
        po.wire_zero_signal(0, parse_device(wired))
    mem.m[8341] = int(clear)
    mem.m[8346] = int(reverse)
    marks: dict[str, set[int]] = {"before": set(), "after": set()}
    for _ in range(5_000):
        axis.inputs(mem)
        mem.x[1] = mem.x[1] != reverse  # keep the zero input's meaning under M8346
        result = po.execute(1, REQ, True)
        if result.complete or result.abnormal:
            break
        if result.direction is not None:
            axis.direction_line = result.direction
        line = po.advance(MS)[0]
        if mem.m[8340]:  # still running (not the interval that stopped at the signal)
            marks["after" if axis.position < DOG[0] else "before"].add(line.zero_stop)
        n = line.pulses
        axis.position += n if axis.direction_line else -n
    assert result.complete
    assert marks["before"] == {0}
    assert marks["after"] == {expected}
