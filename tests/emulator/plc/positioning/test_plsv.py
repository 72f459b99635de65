"""PLSV / DPLSV variable-speed output on Y000 through the CPU's contract.

Expected counts by hand. Without ramps a speed f Hz held over a 1 ms scan advances the exact
position by f / 1000 pulses, and the pulses of an interval are the whole pulses crossed (the
fraction carries). With M8338 ON the defaults (bias 0, max 100 kHz, 100 ms) give a slope of
1e6 Hz/s: a ramp between f1 and f2 takes |f1 - f2| / 1e6 s and covers |f1² - f2²| / 2e6 pulses.

`Program` plays the PLC program of the paper (M200 -> Y010): each scan it copies the direction
operand to the direction line, and the axis moves the way that line says. Like the CPU it
passes the same request object while the speed operand holds (`reuse`), so the port's answer
for an unchanged call is exercised; `reuse=False` builds a fresh request every scan.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from math import floor

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.plc.devices import DeviceMemory
from emulator.plc.ports import PositioningRequest, PositioningResult
from emulator.plc.positioning.devices import POSITIONING_DEFAULTS
from emulator.plc.positioning.outputs import PulseOutputs

MS = 1_000_000
KEY = 4


@dataclass
class Program:
    mem: DeviceMemory = field(default_factory=DeviceMemory)
    po: PulseOutputs = field(init=False)
    direction_line: bool = False
    axis_pls: int = 0
    results: list[PositioningResult] = field(default_factory=list)
    counts: list[int] = field(default_factory=list)
    reuse: bool = True
    request: PositioningRequest | None = None

    def __post_init__(self) -> None:
        self.po = PulseOutputs(self.mem)
        self.po.init_defaults()

    def scan(self, speed_hz: int, *, on: bool = True, name: str = "DPLSV") -> int:
        req = self.request
        if not self.reuse or req is None or (req.instruction, req.frequency_hz) != (name, speed_hz):
            req = self.request = PositioningRequest(name, 0, frequency_hz=speed_hz)
        result = self.po.execute(KEY, req, on)
        if result.direction is not None:
            self.direction_line = result.direction
        n = self.po.advance(MS)[0].pulses
        self.axis_pls += n if self.direction_line else -n
        # every pulse went the way the direction line showed
        assert self.axis_pls == self.po.current_value(0)
        self.results.append(result)
        self.counts.append(n)
        return n

    def run(self, speed_hz: int, scans: int, *, on: bool = True) -> list[int]:
        return [self.scan(speed_hz, on=on) for _ in range(scans)]


def test_fixed_speed_for_k_scans_is_an_exact_count() -> None:
    p = Program()
    assert p.run(1000, 50) == [1] * 50  # 1 kHz: one pulse per ms
    assert p.po.current_value(0) == 50 and p.results[0].direction is True
    p = Program()
    assert p.run(2500, 10) == [2, 3] * 5  # 2.5 per ms: floor(2.5 i) - floor(2.5 (i - 1))
    p = Program()
    assert p.run(-40_000, 25) == [40] * 25
    assert p.results[0].direction is False  # negative speed: reverse from the start scan
    assert p.mem.get_s32("D", 8340) == -1000


def test_16_bit_plsv_runs_the_same() -> None:
    p = Program()
    assert [p.scan(-3000, name="PLSV") for _ in range(4)] == [3] * 4
    assert p.po.current_value(0) == -12


def test_speed_change_without_ramp_holds_from_the_next_interval() -> None:
    p = Program()
    assert p.run(2500, 3) == [2, 3, 2]  # position 7.5: half a pulse pending
    assert p.run(1000, 4) == [1, 1, 1, 1]  # 8.5, 9.5, 10.5, 11.5: the half carries
    assert p.run(3000, 2) == [3, 3]
    assert p.po.current_value(0) == 17  # floor(7.5 + 4 + 6)
    assert not any(r.complete or r.abnormal for r in p.results)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(min_value=1, max_value=100_000), st.integers(1, 20)),
        min_size=1,
        max_size=12,
    )
)
def test_any_same_sign_speed_sequence_counts_the_exact_integral(
    steps: list[tuple[int, int]],
) -> None:
    # No ramp: the exact position after each scan is the sum of f_i * 1 ms; the count up to
    # a scan is its floor.
    p = Program()
    position = Fraction(0)
    for speed_hz, scans in steps:
        for _ in range(scans):
            before = floor(position)
            position += Fraction(speed_hz, 1000)
            assert p.scan(speed_hz) == floor(position) - before
    assert p.po.current_value(0) == floor(position)


@pytest.mark.parametrize("reuse", [True, False])
def test_sign_change_without_ramp_stops_pauses_one_interval_and_reverses(reuse: bool) -> None:
    p = Program(reuse=reuse)
    p.run(1000, 10)
    assert p.run(-1000, 3) == [0, 1, 1]  # stop at once, one interval with no pulses
    assert p.results[10].direction is True  # the scan that sets -1000 still shows forward
    assert p.results[11].direction is False  # shown before the first reverse pulse
    p.run(-1000, 8)
    assert p.po.current_value(0) == 0 and p.axis_pls == 0


def test_speed_zero_stops_and_keeps_the_instruction_active() -> None:
    p = Program()
    assert p.run(5000, 10) == [5] * 10
    assert p.run(0, 5) == [0] * 5
    assert p.mem.m[8340] == 1 and p.mem.m[8348] == 1  # busy / positioning active
    assert not any(r.complete or r.abnormal for r in p.results)
    assert p.run(5000, 2) == [5, 5]  # same direction: no pause
    assert p.po.current_value(0) == 60


def test_m8338_ramps_up_changes_speed_and_stops_with_the_slopes() -> None:
    p = Program()
    p.mem.m[8338] = 1
    counts = p.run(50_000, 100)
    assert sum(counts[:50]) == 1250  # 0 -> 50 kHz in 50 ms
    assert counts[50:] == [50] * 50
    down = p.run(20_000, 40)
    assert sum(down[:30]) == 1050  # (50000² - 20000²) / 2e6 over 30 ms
    assert down[30:] == [20] * 10
    stop = p.run(0, 30)
    assert sum(stop[:20]) == 200 and stop[20:] == [0] * 10  # 20 kHz -> 0 in 20 ms
    assert p.mem.m[8340] == 1  # still active at speed 0
    assert p.po.current_value(0) == 3750 + 1250 + 200


def test_m8338_sign_change_decelerates_pauses_and_runs_the_other_way() -> None:
    p = Program()
    p.mem.m[8338] = 1
    p.run(20_000, 40)  # 200 (ramp, 20 ms) + 20 * 20
    assert p.po.current_value(0) == 600
    back = p.run(-20_000, 60)
    assert sum(back[:20]) == 200  # decel 20 ms, still forward
    assert p.po.current_value(0) == 600 + 200 - sum(back[21:])
    assert back[20] == 0  # the turn interval
    assert all(r.direction is True for r in p.results[40:61])
    assert all(r.direction is False for r in p.results[61:])
    assert sum(back[21:41]) == 200 and back[41:] == [20] * 19  # reverse ramp, then cruise
    assert p.po.current_value(0) == 800 - 200 - 20 * 19


def test_m8338_is_sampled_at_the_start() -> None:
    p = Program()
    p.run(10_000, 5)
    p.mem.m[8338] = 1  # too late for this instruction: it keeps changing speed at once
    assert p.run(30_000, 2) == [30, 30]


def test_limit_in_the_direction_of_travel_stops_with_abnormal_end() -> None:
    p = Program()
    p.run(1000, 5)
    p.mem.m[8344] = 1  # the reverse limit does not stop a forward run
    assert p.run(1000, 2) == [1, 1]
    p.mem.m[8343] = 1
    assert p.run(1000, 3) == [0, 0, 0]  # no ramp: stops at once
    assert p.results[-1].abnormal and not p.results[-1].complete
    assert p.mem.m[8340] == 0


def test_start_toward_an_on_limit_is_refused_but_away_from_it_runs() -> None:
    p = Program()
    p.mem.m[8343] = 1
    assert p.run(1000, 3) == [0, 0, 0] and p.results[0].abnormal
    p.run(1000, 1, on=False)
    assert p.run(-1000, 4) == [1] * 4 and not p.results[-1].abnormal
    # turning back toward the ON limit: stop, no forward pulse, abnormal end
    assert p.run(1000, 2) == [0, 0] and p.results[-1].abnormal
    assert p.po.current_value(0) == -4


@pytest.mark.parametrize("reuse", [True, False])
def test_m8338_limit_decelerates_to_a_stop(reuse: bool) -> None:
    p = Program(reuse=reuse)
    p.mem.m[8338] = 1
    p.run(50_000, 100)
    p.mem.m[8343] = 1
    rest = p.run(50_000, 60)
    assert sum(rest) == 1250 and rest[49] > 0 and rest[50:] == [0] * 10
    assert p.results[-1].abnormal and p.mem.m[8340] == 0
    # M8329 from the scan after the limit was seen, while the output still decelerates
    assert not p.results[100].abnormal and p.results[101].abnormal and rest[1] > 0


def test_contact_off_stops_at_once_without_ramp_and_decelerates_with_it() -> None:
    p = Program()
    p.run(5000, 10)
    assert p.run(5000, 3, on=False) == [0, 0, 0]
    assert not any(r.complete or r.abnormal for r in p.results)
    assert p.mem.m[8340] == 0 and p.mem.m[8348] == 0
    p = Program()
    p.mem.m[8338] = 1
    p.run(50_000, 100)
    rest = p.run(50_000, 60, on=False)
    assert sum(rest) == 1250 and rest[50:] == [0] * 10  # 50 kHz -> 0 in 50 ms
    assert p.mem.m[8340] == 0 and p.po.current_value(0) == 5000


def test_speed_out_of_range_is_an_abnormal_end() -> None:
    for speed in (100_001, -100_001):
        p = Program()
        assert p.run(speed, 2) == [0, 0] and p.results[0].abnormal
        assert p.mem.m[8340] == 0
    p = Program()
    assert p.run(-100_000, 2) == [100, 100]  # the limit itself is accepted
    assert p.run(-200_000, 2) == [0, 0]  # while running: stops (at once, no ramp)
    assert p.results[-2].abnormal and p.results[-1].abnormal
    assert p.run(1000, 2) == [0, 0]  # ended: later speeds need a fresh rising edge


def test_stop_command_and_busy_channel() -> None:
    p = Program()
    p.run(0, 2)  # active at speed 0
    other = PositioningRequest("DDRVI", 0, frequency_hz=1000, pulses=10)
    assert p.po.execute(9, other, True) == PositioningResult()  # refused: channel busy
    p.run(2000, 3)
    p.mem.m[8349] = 1
    assert p.run(2000, 2) == [0, 0] and p.results[-1].abnormal
    assert p.mem.m[8340] == 0


def test_snapshot_restore_mid_speed_change() -> None:
    p = Program()
    p.mem.m[8338] = 1
    p.run(40_000, 30)
    p.run(-10_000, 7)  # decelerating before the turn
    q = Program()
    q.mem.restore(p.mem.snapshot())
    q.po.restore(p.po.snapshot())
    q.direction_line, q.axis_pls = p.direction_line, p.axis_pls
    assert p.run(-10_000, 80) == q.run(-10_000, 80)
    assert p.po.current_value(0) == q.po.current_value(0)


def test_power_on_defaults_table() -> None:
    # docs/hardware.md#fx3u-positioning: bias 0, max 100000, creep 1000, zero-return
    # 50000, accel 100 ms, decel 100 ms; offsets from D8340.
    assert POSITIONING_DEFAULTS == {2: 0, 3: 100_000, 5: 1000, 6: 50_000, 8: 100, 9: 100}
    p = Program()
    for ch in range(3):
        base = 8340 + 10 * ch
        assert p.mem.d[base + 3] == 0x86A0 and p.mem.d[base + 4] == 0x0001  # 100000, low first
        assert p.mem.d[base + 6] == 50_000 and p.mem.d[base + 7] == 0
