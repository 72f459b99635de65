"""Timers, counters, clocks and the scan-time registers, from virtual time only."""

from __future__ import annotations

import itertools

from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.plc.cpu import FX3UCpu

MS = 1_000_000


class Rig:
    def __init__(self, text: str, period_ns: int = MS) -> None:
        self.cpu = FX3UCpu()
        self.cpu.load_program(text)
        self.cpu.run()
        self.mem = self.cpu.memory
        self.now_ns = 0
        self.period_ns = period_ns

    def scan(self, n: int = 1) -> None:
        for _ in range(n):
            self.cpu.scan(self.now_ns, self.period_ns)
            self.now_ns += self.period_ns


def first_on_ms(text: str, contact: int, start_scan: int, limit: int) -> int:
    """Virtual time (ms) of the first scan where TS<contact> is ON, with X0 ON from start."""
    rig = Rig(text)
    for i in range(limit):
        rig.mem.x[0] = 1 if i >= start_scan else 0
        rig.scan()
        if rig.mem.ts[contact]:
            return i
    raise AssertionError("timer never timed out")


def test_100ms_timer_times_out_after_preset_times_100ms() -> None:
    # X0 turns ON in the scan at t = 5 ms; K10 x 100 ms = 1 s later is t = 1005 ms.
    assert first_on_ms("LD X0\nOUT T0 K10\n", 0, 5, 2000) == 1005


def test_10ms_and_1ms_timers() -> None:
    assert first_on_ms("LD X0\nOUT T200 K10\n", 200, 0, 500) == 100
    assert first_on_ms("LD X0\nOUT T256 K7\n", 256, 3, 100) == 10
    assert first_on_ms("LD X0\nOUT T246 K7\n", 246, 3, 100) == 10


def test_current_value_counts_and_stops_at_preset_and_resets_when_coil_off() -> None:
    rig = Rig("LD X0\nOUT T0 K10\n")
    rig.mem.x[0] = 1
    rig.scan(551)  # 550 ms elapsed since the first ON scan
    assert rig.mem.tn[0] == 5 and rig.mem.ts[0] == 0
    rig.scan(2000)
    assert rig.mem.tn[0] == 10 and rig.mem.ts[0] == 1
    rig.mem.x[0] = 0
    rig.scan()
    assert rig.mem.tn[0] == 0 and rig.mem.ts[0] == 0


def test_preset_from_d_register() -> None:
    rig = Rig("LD X0\nOUT T0 D0\n")
    rig.mem.d[0] = 3
    rig.mem.x[0] = 1
    rig.scan(300)
    assert rig.mem.ts[0] == 0
    rig.scan()
    assert rig.mem.ts[0] == 1  # 300 ms elapsed at this scan


def test_retentive_timer_keeps_value_until_rst() -> None:
    rig = Rig("LD X0\nOUT T250 K10\nLD X1\nRST T250\n")
    rig.mem.x[0] = 1
    rig.scan(601)  # 600 ms counted
    rig.mem.x[0] = 0
    rig.scan(300)
    assert rig.mem.tn[250] == 6
    rig.mem.x[0] = 1
    rig.scan(400)  # first ON scan restarts timing: 399 ms more -> 999 ms total
    assert rig.mem.ts[250] == 0
    rig.scan()
    assert rig.mem.ts[250] == 1 and rig.mem.tn[250] == 10
    rig.mem.x[0] = 0
    rig.scan()
    assert rig.mem.ts[250] == 1  # a retentive contact stays ON
    rig.mem.x[1] = 1
    rig.scan()
    assert rig.mem.ts[250] == 0 and rig.mem.tn[250] == 0


@settings(max_examples=40, deadline=None)
@given(period_us=st.integers(100, 7000), scans=st.integers(1, 1500))
def test_no_drift_value_is_floor_of_elapsed_over_resolution(period_us: int, scans: int) -> None:
    """With any scan period the current value is exactly floor(elapsed / 100 ms), capped at
    the preset: the sub-resolution remainder is carried, never lost or doubled."""
    rig = Rig("LD M8000\nOUT T0 K32767\nLD M8000\nOUT T200 K32767\n", period_us * 1000)
    rig.scan(scans + 1)  # the first scan starts the timers; `scans` steps follow
    elapsed_ns = scans * period_us * 1000
    assert rig.mem.tn[0] == elapsed_ns // (100 * MS)
    assert rig.mem.tn[200] == elapsed_ns // (10 * MS)


def test_16bit_counter_counts_rising_edges_and_stops_at_preset() -> None:
    rig = Rig("LD X0\nOUT C0 K3\nLD X1\nRST C0\n")
    for i in range(10):  # 5 rising edges, each held 1 scan then off 1 scan
        rig.mem.x[0] = i % 2 == 0
        rig.scan()
        if i == 2:
            assert rig.mem.cn16[0] == 2 and rig.mem.cs[0] == 0
        if i == 4:
            assert rig.mem.cn16[0] == 3 and rig.mem.cs[0] == 1
    assert rig.mem.cn16[0] == 3
    rig.mem.x[0] = 1
    rig.scan(5)  # held ON: no further counts
    rig.mem.x[1] = 1
    rig.scan()
    assert rig.mem.cn16[0] == 0 and rig.mem.cs[0] == 0


def test_32bit_counter_up_down_with_m8200_and_32bit_preset() -> None:
    rig = Rig("LD X0\nOUT C200 K100000\nLD X1\nOUT M8200\n")
    rig.mem.c32[0] = 99_999
    rig.mem.x[0] = 1
    rig.scan()
    assert rig.mem.c32[0] == 100_000 and rig.mem.cs[200] == 1
    rig.mem.x[0] = 0
    rig.scan()
    rig.mem.x[0] = 1
    rig.scan()
    assert rig.mem.c32[0] == 100_001  # 32-bit counters keep counting past the preset
    rig.mem.x[1] = 1
    for _ in range(2):
        rig.mem.x[0] = 0
        rig.scan()
        rig.mem.x[0] = 1
        rig.scan()
    assert rig.mem.c32[0] == 99_999 and rig.mem.cs[200] == 0


def test_32bit_counter_preset_from_d_pair_and_ring_wrap() -> None:
    rig = Rig("LD X0\nOUT C201 D0\n")
    rig.mem.set_s32("D", 0, -2147483648)
    rig.mem.c32[1] = 2147483647
    rig.mem.x[0] = 1
    rig.scan()
    assert rig.mem.c32[1] == -2147483648 and rig.mem.cs[201] == 1


def test_clock_relays_periods_and_duty() -> None:
    cpu = FX3UCpu()
    cpu.load_program("LD M8000\nOUT M0\n")
    cpu.run()
    for dev, period_ms in ((8011, 10), (8012, 100), (8013, 1000)):
        samples = []
        for t_ms in range(0, 4 * period_ms):
            cpu.scan(t_ms * MS + 10**12, MS)  # any epoch: waveform depends on now_ns only
            samples.append(cpu.memory.m[dev])
        cpu.stop()
        cpu.run()
        assert sum(samples) == 2 * period_ms  # 50 % duty over whole periods
        rises = sum(1 for a, b in itertools.pairwise(samples) if b and not a)
        # 10**12 ns is a whole number of every period: the window starts a period, and the
        # documented phase is ON for the first half, so 4 periods show 3 OFF->ON edges.
        assert samples[0] == 1 and rises == 3
        runs = [len(list(g)) for _, g in itertools.groupby(samples)]
        assert all(r == period_ms // 2 for r in runs[1:-1])
    cpu2 = FX3UCpu()
    cpu2.load_program("LD M8000\nOUT M0\n")
    cpu2.run()
    on = [0] * 4
    for k, t_s in enumerate((0, 29, 30, 59)):
        cpu2.scan(t_s * 1000 * MS, MS)
        on[k] = cpu2.memory.m[8014]
    assert on[0] == on[1] and on[2] == on[3] and on[0] != on[2]  # 30 s half periods


def test_m8002_first_scan_only_and_again_after_stop_run() -> None:
    rig = Rig("LD M8002\nOUT M0\nLD M8000\nOUT M1\nLD M8003\nOUT M2\n")
    rig.scan()
    assert tuple(rig.mem.m[0:3]) == (1, 1, 0)
    rig.scan(3)
    assert tuple(rig.mem.m[0:3]) == (0, 1, 1)
    rig.cpu.stop()
    rig.scan()
    assert rig.mem.m[8000] == 0 and rig.mem.m[8001] == 1
    rig.cpu.run()
    rig.scan()
    assert rig.mem.m[0] == 1


def test_scan_time_registers_in_tenths_of_ms() -> None:
    rig = Rig("LD M8000\nOUT M0\n")
    rig.scan()
    assert (rig.mem.d[8010], rig.mem.d[8011], rig.mem.d[8012]) == (10, 10, 10)
    rig.period_ns = 2_500_000
    rig.scan()
    rig.period_ns = 500_000
    rig.scan()
    assert (rig.mem.d[8010], rig.mem.d[8011], rig.mem.d[8012]) == (5, 5, 25)
