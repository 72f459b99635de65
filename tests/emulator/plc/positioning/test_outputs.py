"""FX3U Y000-Y002 positioning through the CPU's contract (execute each scan, advance after END).

Defaults (docs/hardware.md#fx3u-positioning): bias 0, max 100 kHz, accel = decel = 100 ms, so the
slope is 1e6 Hz/s and a ramp 0 -> f takes f/1e6 s and covers f^2/2e6 pulses.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellspec.errors import DeviceError, StateError
from emulator.plc.devices import DeviceMemory
from emulator.plc.ports import PositioningRequest, PositioningResult
from emulator.plc.positioning.outputs import PulseOutputs

MS = 1_000_000


def _setup() -> tuple[DeviceMemory, PulseOutputs]:
    mem = DeviceMemory()
    po = PulseOutputs(mem)
    po.init_defaults()
    return mem, po


def _scan(
    po: PulseOutputs, key: int, req: PositioningRequest, on: bool = True, dt_ns: int = MS
) -> tuple[PositioningResult, int]:
    result = po.execute(key, req, on)
    return result, po.advance(dt_ns)[req.channel].pulses


def test_defaults_in_the_special_registers() -> None:
    mem, _ = _setup()
    assert mem.get_word("D", 8342) == 0  # bias
    assert mem.get_s32("D", 8343) == 100_000  # max speed
    assert mem.get_word("D", 8345) == 1000  # creep
    assert mem.get_s32("D", 8346) == 50_000  # zero-return speed
    assert mem.get_word("D", 8348) == 100 and mem.get_word("D", 8349) == 100
    assert mem.get_s32("D", 8353) == 100_000 and mem.get_s32("D", 8363) == 100_000  # Y1, Y2


def test_ddrvi_trapezoid_exact_count_time_and_flags() -> None:
    # 20000 pulses at 50 kHz: 50 ms accel (1250), 350 ms cruise (17500), 50 ms decel (1250)
    mem, po = _setup()
    req = PositioningRequest("DDRVI", 1, frequency_hz=50_000, pulses=20_000)
    counts: list[int] = []
    for _ in range(450):
        result, n = _scan(po, 7, req)
        assert not result.complete and result.direction is True
        assert mem.m[8350] == 1 or len(counts) == 449  # Y001 busy (+10)
        counts.append(n)
    assert sum(counts) == 20_000 and counts[-1] > 0
    assert sum(counts[:50]) == 1250 and sum(counts[:100]) == 3750
    assert mem.get_s32("D", 8350) == 20_000  # Y001's current value D8351,D8350
    assert mem.m[8350] == 0 and mem.m[8358] == 1  # no pulses; the output still held
    result, n = _scan(po, 7, req)
    assert result.complete and n == 0
    assert po.execute(7, req, True).complete  # stays while the contact is ON
    assert not po.execute(7, req, False).complete
    assert mem.m[8358] == 0


def test_current_value_counts_down_in_reverse_every_interval() -> None:
    mem, po = _setup()
    req = PositioningRequest("DDRVI", 2, frequency_hz=10_000, pulses=-3000)
    values = []
    for _ in range(400):
        result, _ = _scan(po, 1, req)
        assert result.direction in (False, None) or result.complete
        values.append(mem.get_s32("D", 8360))
    assert values == sorted(values, reverse=True)
    assert values[9] == -50  # 10 ms ramp to 10 kHz: 10000^2 / 2e6 = 50 pulses
    assert values[-1] == -3000


def test_paper_ddrva_100_to_225_and_375_to_225() -> None:
    for start, forward in ((100, True), (375, False)):
        mem, po = _setup()
        mem.set_s32("D", 8340, start)
        req = PositioningRequest("DDRVA", 0, frequency_hz=20_000, pulses=225)
        total = 0
        first, n = _scan(po, 3, req)
        assert first.direction is forward  # set on the start scan
        total += n
        for _ in range(100):
            result, n = _scan(po, 3, req)
            total += n
            assert result.direction is forward  # and kept
        assert total == abs(225 - start)  # 125 and 150 pulses
        assert po.current_value(0) == 225 == mem.get_s32("D", 8340)
        assert po.execute(3, req, True).complete


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(min_value=1, max_value=5 * MS), min_size=1, max_size=200))
def test_interval_splits_give_the_same_state(chunks: list[int]) -> None:
    req = PositioningRequest("DDRVI", 0, frequency_hz=40_000, pulses=12_345)
    mem_a, a = _setup()
    mem_b, b = _setup()
    a.execute(1, req, True)
    b.execute(1, req, True)
    t = 0
    total_b = 0
    for dt in chunks:
        t += dt
        total_b += b.advance(dt)[0].pulses
    whole_ms, rest = divmod(t, MS)
    total_a = sum(a.advance(MS)[0].pulses for _ in range(whole_ms)) + a.advance(rest)[0].pulses
    assert total_a == total_b == mem_b.get_s32("D", 8340) == mem_a.get_s32("D", 8340)
    assert a.snapshot() == b.snapshot()


def test_dplsy_count_zero_runs_until_the_contact_goes_off() -> None:
    mem, po = _setup()
    req = PositioningRequest("DPLSY", 0, frequency_hz=1000, pulses=0)
    counts = [_scan(po, 5, req)[1] for _ in range(2500)]
    assert counts == [1] * 2500  # fixed 1 kHz, no ramp: one pulse per millisecond
    assert mem.m[8340] == 1 and mem.m[8348] == 0  # busy; not a positioning instruction
    assert po.execute(5, req, True).direction is None  # PLSY has no direction operand
    result, n = _scan(po, 5, req, on=False)
    assert n == 0 and not result.complete  # stops at once (PLSY has no ramp)
    assert mem.m[8340] == 0
    assert mem.get_s32("D", 8340) == 2500  # counted up (our choice, docs/positioning.md)


def test_dplsy_with_a_count_completes() -> None:
    _, po = _setup()
    req = PositioningRequest("DPLSY", 0, frequency_hz=1000, pulses=10)
    counts = [_scan(po, 5, req)[1] for _ in range(12)]
    assert counts == [1] * 10 + [0, 0]
    assert po.execute(5, req, True).complete


def _run_then(po: PulseOutputs, req: PositioningRequest, scans: int) -> int:
    return sum(_scan(po, 1, req)[1] for _ in range(scans))


def test_forward_limit_decelerates_to_a_stop_with_abnormal_end() -> None:
    # 50 kHz cruise; at 200 ms 1250 + 150 * 50 = 8750; decel 50 ms covers 1250 more.
    mem, po = _setup()
    req = PositioningRequest("DDRVI", 0, frequency_hz=50_000, pulses=100_000)
    assert _run_then(po, req, 200) == 8750
    mem.m[8343] = 1
    rest = [_scan(po, 1, req) for _ in range(60)]
    assert sum(n for _, n in rest) == 1250
    assert rest[49][1] > 0 and rest[50][1] == 0  # stopped at 250 ms
    assert rest[-1][0].abnormal and not rest[-1][0].complete
    # a fresh start toward the limit is refused with no pulses
    po.execute(1, req, False)
    result, n = _scan(po, 1, req)
    assert result.abnormal and n == 0 and mem.m[8340] == 0


def test_limit_reports_abnormal_end_while_still_decelerating() -> None:
    # The limit is sampled after END (advance): the scan that turns it ON still answers
    # "running"; every later scan answers M8329, the 50 ms of deceleration included.
    mem, po = _setup()
    req = PositioningRequest("DDRVI", 0, frequency_hz=50_000, pulses=100_000)
    _run_then(po, req, 200)
    mem.m[8343] = 1
    rest = [_scan(po, 1, req) for _ in range(3)]
    assert not rest[0][0].abnormal
    assert all(r.abnormal and not r.complete and r.direction is True for r, _ in rest[1:])
    assert all(n > 0 for _, n in rest) and mem.m[8340] == 1  # still pulsing, still busy


def test_current_value_carries_and_borrows_across_its_two_words() -> None:
    # D8341,D8340 is one 32-bit value: 65,500 + 100 = 65,600 = 1 * 65,536 + 64; then
    # 65,600 - 65,700 = -100 = 0xFFFF_FF9C (two's complement).
    mem, po = _setup()
    mem.set_s32("D", 8340, 65_500)
    up = PositioningRequest("DDRVI", 0, frequency_hz=10_000, pulses=100)
    assert _run_then(po, up, 100) == 100
    assert (mem.d[8340], mem.d[8341]) == (64, 1) and po.current_value(0) == 65_600
    po.execute(1, up, False)
    down = PositioningRequest("DDRVI", 0, frequency_hz=10_000, pulses=-65_700)
    _run_then(po, down, 7000)
    assert (mem.d[8340], mem.d[8341]) == (0xFF9C, 0xFFFF) and po.current_value(0) == -100


def test_reverse_limit_does_not_stop_a_forward_move() -> None:
    mem, po = _setup()
    mem.m[8344] = 1
    req = PositioningRequest("DDRVI", 0, frequency_hz=10_000, pulses=500)
    assert _run_then(po, req, 100) == 500


def test_stop_command_stops_at_once() -> None:
    mem, po = _setup()
    req = PositioningRequest("DDRVI", 0, frequency_hz=50_000, pulses=100_000)
    assert _run_then(po, req, 200) == 8750
    mem.m[8349] = 1
    _, n = _scan(po, 1, req)
    assert n == 0 and mem.m[8340] == 0
    assert po.execute(1, req, True).abnormal


def test_contact_off_decelerates_without_complete() -> None:
    mem, po = _setup()
    req = PositioningRequest("DDRVI", 0, frequency_hz=50_000, pulses=100_000)
    assert _run_then(po, req, 200) == 8750
    rest = [_scan(po, 1, req, on=False) for _ in range(60)]
    assert sum(n for _, n in rest) == 1250  # 50 kHz -> 0 at 1e6 Hz/s: 50 ms, 1250 pulses
    assert all(not r.complete and not r.abnormal for r, _ in rest)
    assert mem.get_s32("D", 8340) == 10_000 and mem.m[8340] == 0


def test_busy_channel_refuses_and_needs_a_fresh_edge() -> None:
    _, po = _setup()
    first = PositioningRequest("DDRVI", 0, frequency_hz=10_000, pulses=100)
    second = PositioningRequest("DDRVI", 0, frequency_hz=10_000, pulses=-100)
    po.execute(1, first, True)
    assert po.execute(2, second, True) == PositioningResult()  # refused, no flags
    total = 0
    for _ in range(50):
        po.execute(1, first, True)
        po.execute(2, second, True)
        total += po.advance(MS)[0].pulses
    assert total == 100 and po.current_value(0) == 100  # only the first ran
    po.execute(1, first, False)  # (a finished instruction holds its output while ON)
    po.execute(2, second, False)
    po.execute(2, second, True)  # fresh edge on a free channel
    for _ in range(50):
        po.advance(MS)
        po.execute(2, second, True)
    assert po.current_value(0) == 0


def test_rising_edge_restarts_after_completion() -> None:
    _, po = _setup()
    req = PositioningRequest("DDRVI", 0, frequency_hz=10_000, pulses=100)
    for _ in range(2):
        _run_then(po, req, 40)
        assert po.execute(1, req, True).complete
        po.execute(1, req, False)
    assert po.current_value(0) == 200


def test_out_of_range_operands_end_abnormally_with_no_pulses() -> None:
    for req in (
        PositioningRequest("DDRVI", 0, frequency_hz=9, pulses=100),
        PositioningRequest("DDRVI", 0, frequency_hz=100_001, pulses=100),
        PositioningRequest("DDRVA", 0, frequency_hz=1000, pulses=1_000_000),
        PositioningRequest("DDRVI", 0, frequency_hz=1000, pulses=-1_000_000),
    ):
        mem, po = _setup()
        result, n = _scan(po, 1, req)
        assert result.abnormal and not result.complete and n == 0
        assert mem.m[8340] == 0


def test_zero_distance_completes_on_the_start_scan() -> None:
    mem, po = _setup()
    mem.set_s32("D", 8340, 225)
    result = po.execute(1, PositioningRequest("DDRVA", 0, frequency_hz=1000, pulses=225), True)
    assert result.complete and result.direction is None


def test_power_off_stops_and_loses_the_current_value() -> None:
    mem, po = _setup()
    req = PositioningRequest("DDRVI", 0, frequency_hz=10_000, pulses=1000)
    _run_then(po, req, 20)
    po.power_off()
    assert po.current_value(0) == 0 and po.advance(MS)[0].pulses == 0
    assert mem.m[8340] == 0


def test_snapshot_restore_mid_move() -> None:
    mem, po = _setup()
    req = PositioningRequest("DDRVI", 0, frequency_hz=30_000, pulses=5000)
    _run_then(po, req, 37)
    mem2 = DeviceMemory()
    mem2.restore(mem.snapshot())
    po2 = PulseOutputs(mem2)
    po2.restore(po.snapshot())
    a = [_scan(po, 1, req)[1] for _ in range(300)]
    b = [_scan(po2, 1, req)[1] for _ in range(300)]
    assert a == b and po.current_value(0) == po2.current_value(0) == 5000


def test_bad_requests_raise_clear_errors() -> None:
    _, po = _setup()
    with pytest.raises(DeviceError, match="Y003"):
        po.execute(1, PositioningRequest("DDRVI", 3, frequency_hz=1000, pulses=1), True)
    with pytest.raises(StateError, match="PLSR"):
        po.execute(2, PositioningRequest("PLSR", 0, frequency_hz=1000), True)
    assert po.advance(MS)[0].pulses == 0  # nothing was started
