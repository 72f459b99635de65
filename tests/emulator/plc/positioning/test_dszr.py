"""DSZR's three starting cases on a tiny in-test axis.

The axis is an integer position moved by Y000's pulses in the direction the program's
direction output shows (the program copies the direction operand, as the paper's M200 ->
Y010). DOG (X000) is ON for positions in [100500, 200500]; the zero signal (X001) is ON for
positions p with p % 1000 < 3 (a 3-pulse-wide mark every 1000 pulses); the reverse limit
(M8344, set by the "program") is ON at p <= 0 and the forward limit (M8343) at p >= 400000.
Return speed 20 kHz, creep 1 kHz, slope 1e6 Hz/s (defaults): the deceleration 20 -> 1 kHz
takes 19 ms and covers 199.5 pulses, so creep is reached well inside the DOG.

Moving toward the origin (decreasing p) the zero mark is first seen at p = k*1000 + 2; the
stop takes effect at the next interval, so the axis ends at k*1000 + 2 or one creep pulse
(1 kHz * 1 ms) past it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cellspec.devices import parse_device
from emulator.plc.devices import DeviceMemory
from emulator.plc.ports import PositioningRequest, PositioningResult
from emulator.plc.positioning.outputs import PulseOutputs

MS = 1_000_000
DOG = (100_500, 200_500)
REQ = PositioningRequest("DSZR", 0, dog=parse_device("X000"), zero=parse_device("X001"))


@dataclass
class Axis:
    position: int
    dog: tuple[int, int] = DOG
    direction_line: bool = False  # Y010, copied from the direction operand each scan
    directions: list[bool] = field(default_factory=list)
    lowest: int = 10**9
    zero_edges: list[int] = field(default_factory=list)
    _zero_prev: bool = False

    def inputs(self, mem: DeviceMemory) -> None:
        p = self.position
        mem.x[0] = 1 if self.dog[0] <= p <= self.dog[1] else 0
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
        axis.lowest = min(axis.lowest, axis.position)
        if mem.m[8340]:  # (until the register is cleared at the zero signal)
            # every pulse went the way the direction line said: the register tracks the axis
            assert po.current_value(0) - cv_start == axis.position - p_start
    raise AssertionError("zero return did not end")


def _assert_homed(mem: DeviceMemory, po: PulseOutputs, axis: Axis, mark: int) -> None:
    assert mark - 1 <= axis.position <= mark  # stop within one scan of the zero edge
    assert po.current_value(0) == 0 and mem.get_s32("D", 8340) == 0
    assert mem.m[8340] == 0 and mem.m[8348] == 1  # held while the drive contact is ON
    po.execute(1, REQ, False)
    assert mem.m[8348] == 0


def test_case_a_in_front_of_the_dog() -> None:
    mem, po, axis = _setup(300_000)
    result = _home(mem, po, axis, 20_000)
    assert result.complete
    assert axis.directions == [False]
    _assert_homed(mem, po, axis, 200_002)
    assert axis.zero_edges[-1] == 200_002


def test_case_b_dog_already_on_searches_off_the_dog_first() -> None:
    # docs/hardware.md#positioning-instructions (R): away from the origin until the DOG is
    # OFF, then back onto it; so the
    # mark found is the one past the DOG's far (origin-side entry) edge, as in case A, not the
    # next mark toward the origin from where the axis stood (150,002)
    mem, po, axis = _setup(150_500)
    result = _home(mem, po, axis, 5_000)
    assert result.complete and axis.directions == [True, False]
    assert axis.lowest >= 150_500  # it never went toward the origin before leaving the DOG
    _assert_homed(mem, po, axis, 200_002)


def test_case_c_beyond_the_dog_reverses_at_the_limit() -> None:
    mem, po, axis = _setup(50_000)
    result = _home(mem, po, axis, 100_000)
    assert result.complete
    assert axis.lowest <= 0  # it ran onto the reverse limit
    assert axis.directions == [False, True, False]  # toward, away, toward again
    _assert_homed(mem, po, axis, 200_002)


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
    axis.dog = (0, 150_000)  # raw DOG input OFF above 150,000 ...
    mem.m[8345] = 1  # ... but logic-reversed, so DOG reads ON there: case B, searching down
    result = _home(mem, po, axis, 5_000)
    assert result.complete and axis.directions == [False, True]
    # back up onto the DOG (above 150,000), the mark is first seen at p = 151000
    assert 151_000 <= axis.position <= 151_001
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
