"""FX2N-1PG: buffer memory, positioning, zero return, JOG, STOP and the output formats.

Kinematics by hand as for the FX3U: max 100 kHz, bias 0, #15 = 100 ms gives 1e6 Hz/s; a
ramp 0 -> f covers f^2 / 2e6 pulses in f / 1e6 s.
"""

from __future__ import annotations

import pytest

from cellspec.errors import DeviceError
from emulator.pulse_unit.fx2n_1pg import FX2N1PG
from emulator.signals import ZERO_STOP_CLEAR, LineSignal

MS = 1_000_000
READY, FORWARD, ZERO_DONE, ERROR, DONE = 1, 2, 4, 16, 32


def _write32(pg: FX2N1PG, low_bfm: int, value: int) -> None:
    pg.write_bfm(low_bfm, value & 0xFFFF)
    pg.write_bfm(low_bfm + 1, (value >> 16) & 0xFFFF)


def _read32(pg: FX2N1PG, low_bfm: int) -> int:
    v = pg.read_bfm(low_bfm) | (pg.read_bfm(low_bfm + 1) << 16)
    return v - (1 << 32) if v & 0x80000000 else v


def _run(pg: FX2N1PG, scans: int, **inputs: bool) -> list[tuple[LineSignal, LineSignal]]:
    kw = {"dog": False, "pg0": False, **inputs}
    return [pg.advance(MS, **kw) for _ in range(scans)]


def test_model_code_and_defaults() -> None:
    pg = FX2N1PG()
    assert pg.read_bfm(30) == 5110
    assert _read32(pg, 4) == 100_000  # max speed
    assert pg.read_bfm(6) == 0  # bias
    assert _read32(pg, 7) == 10_000  # JOG
    assert _read32(pg, 9) == 50_000 and pg.read_bfm(11) == 1000  # zero-return high / creep
    assert pg.read_bfm(12) == 10 and pg.read_bfm(15) == 100
    assert pg.read_bfm(28) & READY


def test_bfm_access_errors_and_read_only_words() -> None:
    pg = FX2N1PG()
    with pytest.raises(DeviceError, match="#32"):
        pg.read_bfm(32)
    with pytest.raises(DeviceError, match="16-bit"):
        pg.write_bfm(17, 0x10000)
    pg.write_bfm(30, 1234)  # ignored, as the unit ignores TO to its model code
    assert pg.read_bfm(30) == 5110
    _write32(pg, 17, -70_000)  # two's complement over two words, low first
    assert (pg.read_bfm(17), pg.read_bfm(18)) == (0xEEE90 & 0xFFFF, 0xFFFE)


def test_absolute_positioning_pls_dir_count_time_and_status() -> None:
    # 20000 pulses at 50 kHz: 50 + 350 + 50 ms = 450 ms (same trapezoid as the FX3U test)
    pg = FX2N1PG()
    pg.write_bfm(3, 1 << 8)  # PLS/DIR, as the paper sets
    _write32(pg, 17, 20_000)
    _write32(pg, 19, 50_000)
    pg.write_bfm(25, 1 << 9)  # start (rising edge), absolute
    assert not pg.read_bfm(28) & READY
    lines = _run(pg, 451)
    fp = [f.pulses for f, _ in lines]
    assert sum(fp) == 20_000 and fp[449] > 0 and fp[450] == 0
    assert all(r.level and r.pulses == 0 for _, r in lines)  # RP = direction, ON = forward
    status = pg.read_bfm(28)
    assert status & READY and status & DONE and status & FORWARD
    assert _read32(pg, 26) == 20_000
    # a second absolute move to 15000 goes back by 5000: RP drops to OFF
    pg.write_bfm(25, 0)
    _write32(pg, 17, 15_000)
    pg.write_bfm(25, 1 << 9)
    assert not pg.read_bfm(28) & DONE  # cleared by the start
    lines = _run(pg, 200)
    assert sum(f.pulses for f, _ in lines) == 5000
    assert all(not r.level for _, r in lines)
    assert _read32(pg, 26) == 15_000 and not pg.read_bfm(28) & FORWARD


def test_relative_positioning_fp_rp_format() -> None:
    pg = FX2N1PG()  # #3 b8 = 0: forward pulses on FP, reverse pulses on RP
    _write32(pg, 17, -3000)
    _write32(pg, 19, 10_000)
    pg.write_bfm(25, (1 << 8) | (1 << 9))  # relative, start
    lines = _run(pg, 400)
    assert sum(r.pulses for _, r in lines) == 3000
    assert all(f == LineSignal() for f, _ in lines)
    assert all(not r.level for _, r in lines)  # both lines rest OFF
    assert _read32(pg, 26) == -3000
    pg.write_bfm(25, 1 << 8)
    pg.write_bfm(25, (1 << 8) | (1 << 9))  # the same relative move again
    lines = _run(pg, 400)
    assert _read32(pg, 26) == -6000


def _relative_move(pg: FX2N1PG, distance_pls: int, scans: int) -> None:
    _write32(pg, 17, distance_pls)
    _write32(pg, 19, 10_000)
    pg.write_bfm(25, 1 << 8)
    pg.write_bfm(25, (1 << 8) | (1 << 9))  # relative, start
    _run(pg, scans)


def test_current_address_carries_borrows_and_flags_overflow() -> None:
    # #27,#26 is one 32-bit value: 65,500 + 100 = 65,600 = 1 * 65,536 + 64; 65,600 - 65,700
    # = -100 = 0xFFFF_FF9C. Then 2^31 - 16 + 100 passes 2^31 - 1 and wraps to
    # 2^31 + 84 - 2^32 = -2,147,483,564, with #28 b3 (overflow).
    pg = FX2N1PG()
    _write32(pg, 26, 65_500)
    _relative_move(pg, 100, 100)
    assert (pg.read_bfm(26), pg.read_bfm(27)) == (64, 1)
    _relative_move(pg, -65_700, 7000)
    assert (pg.read_bfm(26), pg.read_bfm(27)) == (0xFF9C, 0xFFFF)
    assert not pg.read_bfm(28) & 8
    _write32(pg, 26, (1 << 31) - 16)
    _relative_move(pg, 100, 100)
    assert _read32(pg, 26) == -2_147_483_564 and pg.read_bfm(28) & 8


def test_an_unchanged_command_word_does_not_start_again() -> None:
    # TO #25 runs every scan; only a rising b9 starts a move (three writes, one move).
    pg = FX2N1PG()
    _write32(pg, 17, 500)
    _write32(pg, 19, 10_000)
    for _ in range(3):
        pg.write_bfm(25, (1 << 8) | (1 << 9))
        _run(pg, 100)
    assert _read32(pg, 26) == 500 and pg.read_bfm(28) & DONE


def test_out_of_range_speed_sets_an_error_until_reset() -> None:
    pg = FX2N1PG()
    _write32(pg, 17, 1000)
    _write32(pg, 19, 0)  # speed I = 0 Hz
    pg.write_bfm(25, 1 << 9)
    assert pg.read_bfm(28) & ERROR and pg.read_bfm(29) == 191  # 10 x BFM#19 + 1
    assert sum(f.pulses for f, _ in _run(pg, 10)) == 0
    _write32(pg, 19, 1000)
    pg.write_bfm(25, 0)
    pg.write_bfm(25, 1 << 9)  # refused while the error is pending
    assert sum(f.pulses for f, _ in _run(pg, 10)) == 0
    pg.write_bfm(25, 1)  # error reset
    assert not pg.read_bfm(28) & ERROR and pg.read_bfm(29) == 0
    pg.write_bfm(25, 1 << 9)
    assert sum(f.pulses for f, _ in _run(pg, 1100)) == 1000


def test_jog_forward_while_held() -> None:
    # JOG 10 kHz: 10 ms ramp (50 pulses); held 300 ms -> 50 + 290 * 10 = 2950; 10 ms decel: 50
    pg = FX2N1PG()
    pg.write_bfm(3, 1 << 8)
    pg.write_bfm(25, 1 << 4)
    held = sum(f.pulses for f, _ in _run(pg, 300))
    assert held == 2950
    pg.write_bfm(25, 0)
    after = _run(pg, 20)
    assert sum(f.pulses for f, _ in after) == 50
    assert pg.read_bfm(28) & READY and not pg.read_bfm(28) & DONE
    assert _read32(pg, 26) == 3000


def test_stop_command_and_stop_input_decelerate() -> None:
    for use_input in (False, True):
        pg = FX2N1PG()
        _write32(pg, 17, 100_000)
        _write32(pg, 19, 50_000)
        pg.write_bfm(25, 1 << 9)
        assert sum(f.pulses + r.pulses for f, r in _run(pg, 200)) == 8750  # 1250 + 150 * 50
        if use_input:
            rest = _run(pg, 60, stop=True)
        else:
            pg.write_bfm(25, (1 << 9) | (1 << 1))
            rest = _run(pg, 60)
        assert sum(f.pulses + r.pulses for f, r in rest) == 1250  # 50 kHz -> 0 in 50 ms
        status = pg.read_bfm(28)
        assert status & READY and not status & DONE
        assert _read32(pg, 26) == 10_000


def test_zero_return_counts_zero_point_signals_after_the_dog() -> None:
    # Axis: DOG ON for p in [100500, 200500]; PG0 ON when p % 1000 < 3. Return toward
    # decreasing address at 20 kHz, creep 1 kHz, count 2 PG0 edges from the DOG front end:
    # edges at 200002 and 199002 -> stop there (or one creep pulse past).
    pg = FX2N1PG()
    pg.write_bfm(3, 1 << 8)
    _write32(pg, 9, 20_000)
    pg.write_bfm(12, 2)
    _write32(pg, 13, 500)  # zero-point address
    _write32(pg, 26, 777)  # some current address before the return
    pg.write_bfm(25, 1 << 6)
    p = 300_000
    for _ in range(20_000):
        fp, rp = pg.advance(MS, dog=100_500 <= p <= 200_500, pg0=p % 1000 < 3)
        p += fp.pulses if rp.level else -fp.pulses
        if pg.read_bfm(28) & READY:
            break
    assert pg.read_bfm(28) & ZERO_DONE
    assert 199_001 <= p <= 199_002
    assert _read32(pg, 26) == 500
    # CLR (to the drive's CR) is ON for 20 ms from the end of the return, also across a
    # snapshot: ON after 9 more 1 ms intervals, OFF after the 20th.
    assert pg.clr
    _run(pg, 9)
    copy = FX2N1PG()
    copy.restore(pg.snapshot())
    assert copy.clr
    _run(copy, 10)
    assert copy.clr
    _run(copy, 1)
    assert not copy.clr


def test_snapshot_restore_and_power_off() -> None:
    pg = FX2N1PG()
    _write32(pg, 17, 5000)
    _write32(pg, 19, 20_000)
    pg.write_bfm(25, 1 << 9)
    _run(pg, 37)
    twin = FX2N1PG()
    twin.restore(pg.snapshot())
    assert _run(pg, 300) == _run(twin, 300)
    assert _read32(twin, 26) == 5000
    pg.power_off()
    assert _read32(pg, 26) == 0 and pg.read_bfm(28) == READY


def test_zero_return_with_no_zero_signals_stops_at_the_dog_front_end() -> None:
    # #12 = 0: stop as soon as the DOG is seen (sampled at the next interval). Return speed
    # 1 kHz (= creep, no ramp to speak of) from 1010 toward a DOG at p <= 1000.
    pg = FX2N1PG()
    pg.write_bfm(3, 1 << 8)
    _write32(pg, 9, 1000)
    pg.write_bfm(12, 0)
    pg.write_bfm(25, 1 << 6)
    p = 1010
    for _ in range(100):
        fp, rp = pg.advance(MS, dog=p <= 1000, pg0=False)
        p += fp.pulses if rp.level else -fp.pulses
        if pg.read_bfm(28) & READY:
            break
    assert pg.read_bfm(28) & ZERO_DONE
    assert 999 <= p <= 1000 and _read32(pg, 26) == 0


def test_the_last_zero_point_signal_due_arms_the_zero_stop_on_the_lines() -> None:
    # PG0 is counted in hardware: while the signal that ends the count is due, FP and RP carry
    # ZERO_STOP_CLEAR (the drive stops the pulses and clears its droop at its Z phase); before
    # it (fast, decelerating, the first of #12 = 2 signals), and after the stop, they do not.
    # b13 = 1: the count starts at the DOG's rear end (DSZR's rule), here 100500 going down.
    pg = FX2N1PG()
    pg.write_bfm(3, 1 << 8 | 1 << 13)
    _write32(pg, 9, 20_000)
    pg.write_bfm(12, 2)
    pg.write_bfm(25, 1 << 6)
    p, armed_at, count_started = 300_000, [], False
    for _ in range(20_000):
        dog = 100_500 <= p <= 101_500
        fp, rp = pg.advance(MS, dog=dog, pg0=p % 1000 < 3)
        count_started = count_started or (p < 100_500)
        assert fp.zero_stop == rp.zero_stop
        if fp.zero_stop:
            assert fp.zero_stop == ZERO_STOP_CLEAR and count_started
            armed_at.append(p)
        p += fp.pulses if rp.level else -fp.pulses
        if pg.read_bfm(28) & READY:
            break
    assert pg.read_bfm(28) & ZERO_DONE
    assert 99_001 <= p <= 99_002  # two signals from the rear end: 100002, then 99002
    # armed from the interval whose start counted the first signal (100002) until the stop
    assert max(armed_at) == 100_002 and min(armed_at) > 99_001
    assert pg.advance(MS, dog=False, pg0=False)[0].zero_stop == 0
