"""Issue 12 items 5-7 on the FX3U's Y000-Y002, through the CPU's contract (execute each scan,
advance after END): PLSY follows its frequency operand, the ramp and bias ranges, and a
finished instruction keeps its output while its drive contact stays ON
(docs/hardware.md#positioning-instructions, all R).

Defaults: bias 0, max 100 kHz, accel = decel = 100 ms. Expected counts are worked by hand from
x(t) = v0·t + a·t²/2 with a = (max − bias) / time.
"""

from __future__ import annotations

from emulator.plc.devices import DeviceMemory
from emulator.plc.ports import PositioningRequest, PositioningResult
from emulator.plc.positioning.outputs import PulseOutputs

MS = 1_000_000


def _setup() -> tuple[DeviceMemory, PulseOutputs]:
    mem = DeviceMemory()
    po = PulseOutputs(mem)
    po.init_defaults()
    return mem, po


def _scan(po: PulseOutputs, key: int, req: PositioningRequest, on: bool = True) -> int:
    po.execute(key, req, on)
    return po.advance(MS)[req.channel].pulses


def _plsy(hz: int, pulses: int = 0) -> PositioningRequest:
    return PositioningRequest("DPLSY", 0, frequency_hz=hz, pulses=pulses)


# ---- item 5: PLSY follows its frequency operand; the count is taken at the start ----
def test_plsy_without_a_count_follows_a_new_frequency_from_the_next_interval() -> None:
    mem, po = _setup()
    first = [_scan(po, 1, _plsy(1000)) for _ in range(10)]
    then = [_scan(po, 1, _plsy(2500)) for _ in range(4)]
    assert first == [1] * 10
    assert then == [2, 3, 2, 3]  # 2.5 pulses per ms: floor(2.5 k) = 2, 5, 7, 10
    assert mem.get_s32("D", 8340) == 20


def test_plsy_with_a_count_keeps_the_count_taken_at_its_start() -> None:
    mem, po = _setup()
    counts = [_scan(po, 1, _plsy(1000, 100)) for _ in range(40)]
    # 10 kHz from now on, and a new count operand that must be ignored
    counts += [_scan(po, 1, _plsy(10_000, 500)) for _ in range(10)]
    assert counts == [1] * 40 + [10] * 6 + [0] * 4  # the remaining 60 pulses at 10 per ms
    assert mem.get_s32("D", 8340) == 100
    assert po.execute(1, _plsy(10_000, 500), True).complete


def test_plsy_frequency_out_of_range_while_running_stops_at_once_abnormally() -> None:
    mem, po = _setup()
    for _ in range(5):
        _scan(po, 1, _plsy(1000))
    assert _scan(po, 1, _plsy(0)) == 0
    assert mem.m[8340] == 0
    assert po.execute(1, _plsy(0), True).abnormal  # M8329 while the contact stays ON


# ---- item 6: D8348/D8349 50-5000 ms and bias <= max/10, clamped ----
def _first_ms_counts(setup: dict[int, int], scans: int) -> list[int]:
    mem, po = _setup()
    for reg, word in setup.items():
        mem.d[reg] = word
    req = PositioningRequest("DDRVI", 0, frequency_hz=100_000, pulses=900_000)
    return [_scan(po, 1, req) for _ in range(scans)]


def test_an_acceleration_time_below_50_ms_is_50_ms_not_an_instant_step() -> None:
    # 50 ms to 100 kHz: a = 2e6 Hz/s, x(10 ms) = 1e6 · 1e-4 = 100 pulses (0 ms would give 1000)
    for word in (0, 10, 0xFFFF):  # 0, 10 and -1 ms
        assert sum(_first_ms_counts({8348: word}, 10)) == 100


def test_an_acceleration_time_above_5000_ms_is_5000_ms() -> None:
    # 5000 ms to 100 kHz: a = 2e4 Hz/s, x(100 ms) = 1e4 · 1e-2 = 100 pulses
    assert sum(_first_ms_counts({8348: 6000}, 100)) == 100


def test_a_deceleration_time_below_50_ms_is_50_ms() -> None:
    # contact OFF at 100 kHz: 50 ms down at 2e6 Hz/s covers 100k² / 4e6 = 2500 pulses
    mem, po = _setup()
    mem.d[8349] = 0
    mem.d[8348] = 50
    req = PositioningRequest("DDRVI", 0, frequency_hz=100_000, pulses=900_000)
    for _ in range(60):  # up in 50 ms, then cruising
        _scan(po, 1, req)
    rest = [_scan(po, 1, req, on=False) for _ in range(60)]
    assert sum(rest) == 2500 and rest[49] > 0 and rest[50] == 0


def test_a_bias_above_a_tenth_of_the_max_speed_is_a_tenth() -> None:
    # bias 20 kHz with max 100 kHz runs as 10 kHz: the first ms carries 10 + 0.45 = 10 pulses
    # (a = 90 kHz / 100 ms); at 20 kHz it would be 20 + 0.4 = 20
    assert _first_ms_counts({8342: 20_000}, 1) == [10]
    assert _first_ms_counts({8342: 10_000}, 1) == [10]


def test_a_negative_bias_is_an_abnormal_end_with_no_pulses() -> None:
    mem, po = _setup()
    mem.d[8342] = 0xFFFF  # -1 Hz
    req = PositioningRequest("DDRVI", 0, frequency_hz=1000, pulses=100)
    assert po.execute(1, req, True).abnormal
    assert po.advance(MS)[0].pulses == 0 and mem.m[8340] == 0


def test_plsv_with_ramps_uses_the_clamped_times_too() -> None:
    # M8338 ON, D8348 = 0: PLSV ramps in 50 ms, x(10 ms) = 100 pulses as for DDRVI
    mem, po = _setup()
    mem.m[8338] = 1
    mem.d[8348] = 0
    req = PositioningRequest("DPLSV", 0, frequency_hz=100_000)
    assert sum(_scan(po, 1, req) for _ in range(10)) == 100


# ---- item 7: a finished instruction keeps its output while its contact stays ON ----
def test_a_finished_instruction_holds_its_output_until_its_contact_goes_off() -> None:
    mem, po = _setup()
    first = PositioningRequest("DDRVI", 0, frequency_hz=10_000, pulses=100)
    second = PositioningRequest("DDRVI", 0, frequency_hz=10_000, pulses=-100)
    total = sum(_scan(po, 1, first) for _ in range(50))
    assert total == 100 and po.execute(1, first, True).complete
    assert mem.m[8340] == 0 and mem.m[8348] == 1  # no pulses, still the output's instruction
    assert po.execute(2, second, True) == PositioningResult()  # not executed
    assert po.advance(MS)[0].pulses == 0 and mem.m[8348] == 1
    po.execute(1, first, False)  # the first contact goes OFF: the output is free
    assert mem.m[8348] == 0
    assert sum(_scan(po, 2, second) for _ in range(50)) == 0  # its edge was consumed
    po.execute(2, second, False)
    assert sum(_scan(po, 2, second) for _ in range(50)) == 100  # a fresh edge runs (back)
    assert po.current_value(0) == 0 and mem.m[8348] == 1


def test_an_abnormal_end_holds_the_output_too_and_plsy_holds_without_m8348() -> None:
    mem, po = _setup()
    mem.m[8343] = 1  # forward limit ON: a forward DDRVI is refused, holds nothing
    fwd = PositioningRequest("DDRVI", 0, frequency_hz=1000, pulses=10)
    assert po.execute(1, fwd, True).abnormal and mem.m[8348] == 0
    mem.m[8343] = 0
    plsy = _plsy(1000, 5)
    assert sum(_scan(po, 3, plsy) for _ in range(10)) == 5
    assert po.execute(3, plsy, True).complete and mem.m[8340] == 0 and mem.m[8348] == 0
    assert sum(_scan(po, 4, fwd) for _ in range(20)) == 0  # PLSY still holds Y000
    po.execute(3, plsy, False)
    po.execute(4, fwd, False)
    assert sum(_scan(po, 4, fwd) for _ in range(20)) == 10


def test_started_names_the_channels_a_scan_started_until_advance() -> None:
    _, po = _setup()
    po.execute(1, PositioningRequest("DDRVI", 2, frequency_hz=1000, pulses=10), True)
    po.execute(2, PositioningRequest("DDRVI", 0, frequency_hz=1000, pulses=10), True)
    assert po.started == 0b101
    po.advance(MS)
    assert po.started == 0
    po.execute(1, PositioningRequest("DDRVI", 2, frequency_hz=1000, pulses=10), True)
    assert po.started == 0  # running, not a start
