"""MR-J4-A model: gear, loop, outputs, alarms, stroke ends, EM2, reset, state machine.

Expected values are derived by hand in the comments (first-order loop: droop = v/Kp at steady
speed, droop(t) = droop0·e^(−Kp·t) after the command stops; docs/hardware.md#mr-j4-a MR-J4-A rows).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellspec.errors import DeviceError, ParameterError, StateError
from emulator.drive.mrj4a import MRJ4A, DriveParams, DriveState
from emulator.signals import LineSignal
from tests.helpers.drive import servo_on, wait_rd

N = 4_194_304  # encoder pulses per revolution
MS = 1_000_000  # ns
KP = 37.0
FWD = LineSignal(0, True)  # sign line ON = forward (pulse + sign, positive logic)
REV = LineSignal(0, False)
IDLE = LineSignal()


def make(**kw: int | float) -> MRJ4A:
    """A drive with the servo on and RD reached (RD_DELAY_NS of idle intervals after SON)."""
    params = {"pa13": 0x0001, "pa05": 10000, **kw}
    return servo_on(MRJ4A(DriveParams(**params)))  # type: ignore[arg-type]


def run(d: MRJ4A, ms: int, pulses: int = 0, sign: LineSignal = FWD) -> None:
    for _ in range(ms):
        d.advance(MS, LineSignal(pulses, False), sign)


# ---- electronic gear ----------------------------------------------------------------------
def test_pa05_sets_pulses_per_revolution() -> None:
    d = make()
    run(d, 100, 100)  # 10,000 command pulses at PA05 = 10000 = one revolution
    assert d.command_position_enc == N
    run(d, 500)
    assert d.position_enc == N and d.droop_enc == 0


def test_fractional_gear_keeps_the_remainder() -> None:
    d = make(pa21=0x0001, pa06=3, pa07=7)
    seen = []
    for _ in range(7):
        d.advance(MS, LineSignal(1, False), FWD)
        seen.append(d.command_position_enc)
    assert seen == [0, 0, 1, 1, 2, 2, 3]  # floor(3k/7), k = 1..7
    for _ in range(7):
        d.advance(MS, LineSignal(1, False), REV)
    assert d.command_position_enc == 0


@settings(max_examples=50, deadline=None)
@given(
    st.integers(1, 5000),
    st.integers(1, 5000),
    st.lists(st.integers(-150, 150), min_size=1, max_size=40),
)
def test_gear_never_loses_or_doubles_a_pulse(cmx: int, cdv: int, moves: list[int]) -> None:
    if not 1 / 27649 < cmx / cdv < 8484:
        return
    d = make(pa21=0x0001, pa06=cmx, pa07=cdv)
    for m in moves:
        d.advance(MS, LineSignal(abs(m), False), FWD if m >= 0 else REV)
    total = sum(moves)
    assert d.monitor().cumulative_command_pls == total
    assert d.command_position_enc == (total * cmx) // cdv


# ---- position loop --------------------------------------------------------------------------
def test_droop_at_steady_speed_is_v_over_kp() -> None:
    d = make()
    run(d, 1000, 100)  # 100 kpps × 419.4304 enc/pulse = 41,943,040 enc/s = 600 r/min
    v = 100_000 * N / 10000
    assert abs(d.droop_enc - v / KP) <= 1  # 1,133,595.7
    m = d.monitor()
    # the command moves in whole encoder pulses (41,943 or 41,944 per ms): ±1e-5 of jitter
    assert m.motor_speed_rpm == pytest.approx(600.0, rel=1e-5)
    assert m.command_pulse_frequency_kpps == pytest.approx(100.0)
    assert m.droop_pls == d.droop_enc


def test_step_response_time_constant_is_one_over_kp() -> None:
    d = make(pa13=0x0001, max_input_pps=4_000_000)
    d.advance(100_000, LineSignal(400, False), FWD)  # 400 pulses in 0.1 ms: a near step
    e0 = d.command_position_enc - d.position_continuous_enc
    d.advance(round(1e9 / KP), IDLE, FWD)  # one time constant
    e1 = d.command_position_enc - d.position_continuous_enc
    assert e1 / e0 == pytest.approx(math.exp(-1.0), rel=1e-6)


def test_inp_zsp_rd_timing_after_the_command_stops() -> None:
    d = make()
    assert d.rd and d.inp and d.zsp
    run(d, 1000, 100)
    assert not d.inp and not d.zsp
    # After the stop droop = D·e^(−37 t), D = 1,133,595.7 enc; speed = 600·e^(−37 t) r/min.
    # ZSP (≤ 50 r/min): t ≥ ln(12)/37 = 67.2 ms → first ON at 68 ms.
    # INP (≤ PA10 = 100 command pulses = 41,943.04 enc): t ≥ ln(27.03)/37 = 89.1 ms → 90 ms.
    zsp_at = inp_at = None
    for k in range(1, 200):
        d.advance(MS, IDLE, FWD)
        if d.zsp and zsp_at is None:
            zsp_at = k
        if d.inp and inp_at is None:
            inp_at = k
    assert (zsp_at, inp_at) == (68, 90)
    d.set_inputs(son=False)
    assert not d.rd and not d.inp and d.state is DriveState.READY


def test_speed_is_limited_to_max_speed() -> None:
    # PA05 = 1000: 150 pulses/ms = 150 rev/s. Droop 4.054·(1 − e^(−37t)) rev reaches the
    # saturation droop 100/37 rev at t = ln 3/37 = 29.7 ms; from then on the motor runs at
    # exactly 6000 r/min while the droop grows 50 rev/s (AL.52 at 3 rev, t = 35.6 ms).
    d = make(pa05=1000)
    run(d, 29, 150)
    assert d.monitor().motor_speed_rpm < 6000.0
    run(d, 1, 150)
    assert d.monitor().motor_speed_rpm == 6000.0
    run(d, 5, 150)
    assert d.alarm is None
    run(d, 1, 150)
    assert d.alarm == 0x52


# ---- OP (Z phase) ---------------------------------------------------------------------------
def test_op_once_per_revolution_over_ten_revolutions() -> None:
    d = make()
    run(d, 50, 100)  # to 0.5 rev
    run(d, 600)
    assert d.monitor().position_within_rev_pls == N // 2
    edges, last = 0, d.op
    assert not last
    for _ in range(1000):  # 100,000 pulses = 10 rev at 0.01 rev/ms
        d.advance(MS, LineSignal(100, False), FWD)
        edges += d.op and not last
        last = d.op
    for _ in range(600):
        d.advance(MS, IDLE, FWD)
        edges += d.op and not last
        last = d.op
    assert edges == 10
    assert d.position_enc == 10 * N + N // 2


# ---- alarms ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("pa13", "max_pps", "ok_pulses"),
    [(0x0301, 4_000_000, 200), (0x0201, 4_000_000, 500), (0x0001, 200_000, 200)],
)
def test_al35_above_the_filter_or_input_limit(pa13: int, max_pps: int, ok_pulses: int) -> None:
    d = make(pa13=pa13, max_input_pps=max_pps)
    d.advance(MS, LineSignal(ok_pulses, False), FWD)  # exactly at the limit: accepted
    assert d.alarm is None
    d.advance(MS, LineSignal(ok_pulses + 1, False), FWD)
    assert d.alarm == 0x35 and not d.alm and not d.rd
    assert d.monitor().cumulative_command_pls == ok_pulses  # the excess burst is not taken


def test_al35_reset_only_once_the_input_is_slow_again() -> None:
    d = make(pa13=0x0301)
    d.advance(MS, LineSignal(300, False), FWD)
    assert d.alarm == 0x35
    d.advance(MS, LineSignal(300, False), FWD)
    assert d.reset() is False and d.alarm == 0x35
    d.advance(MS, IDLE, FWD)
    assert d.reset() is True
    assert d.alarm is None and d.alm and not d.rd  # SON still on: RD after the RD delay
    assert wait_rd(d) == 100


def test_al52_when_the_command_outruns_the_motor() -> None:
    # PA05 = 1000: 200 pulses/ms = 200 rev/s against a 100 rev/s motor. Linear phase: droop
    # 5.405·(1 − e^(−37t)) rev reaches the saturation droop 100/37 = 2.703 rev at
    # t = ln 2/37 = 18.73 ms, then grows at 100 rev/s: 3 rev at 18.73 + 2.97 = 21.70 ms.
    d = make(pa05=1000)
    run(d, 21, 200)
    assert d.alarm is None
    run(d, 1, 200)
    assert d.alarm == 0x52 and not d.alm and not d.rd and d.state is DriveState.ALARM
    run(d, 200, 200)
    assert d.zsp and d.droop_enc == 0  # stopped, droop cleared with the servo off
    assert d.reset() is True and wait_rd(d) == 100


def test_al52_with_a_blocked_motor_at_exactly_three_revolutions() -> None:
    d = make()
    d.set_blocked(True)
    run(d, 300, 100)  # 30,000 pulses = 12,582,912 enc = exactly 3 rev: not beyond
    assert d.alarm is None and d.droop_enc == 3 * N
    run(d, 1, 100)
    assert d.alarm == 0x52


def test_res_input_rising_edge_resets() -> None:
    d = make()
    d.set_blocked(True)
    run(d, 301, 100)
    assert d.alarm == 0x52
    d.set_blocked(False)
    d.set_inputs(son=True, res=True)
    assert d.alarm is None and not d.rd  # READY: RD follows after the RD delay
    assert wait_rd(d) == 100
    d.set_inputs(son=True, res=True)  # held: no new edge, no error
    with pytest.raises(StateError, match="no alarm"):
        d.reset()


# ---- stroke ends, EM2 -----------------------------------------------------------------------
def test_lsp_open_ignores_forward_pulses_and_stops() -> None:
    d = make()
    run(d, 100, 100)
    assert d.monitor().motor_speed_rpm > 500
    d.set_inputs(son=True, lsp=False)
    assert d.warning == 0x99
    run(d, 1, 100)
    held = d.position_enc
    # stopped: only the sub-pulse residue of rounding the held position remains
    assert abs(d.monitor().motor_speed_rpm) < 1e-3 and d.droop_enc == 0
    run(d, 50, 100)
    assert d.position_enc == held and d.monitor().cumulative_command_pls == 10000
    run(d, 10, 100, REV)  # away from the stroke end is allowed
    assert d.monitor().cumulative_command_pls == 9000


def test_lsn_open_ignores_reverse_pulses() -> None:
    d = make()
    d.set_inputs(son=True, lsn=False)
    run(d, 10, 100, REV)
    assert d.monitor().cumulative_command_pls == 0 and d.position_enc == 0
    run(d, 10, 100, FWD)
    assert d.monitor().cumulative_command_pls == 1000


def test_em2_forced_stop_decelerates_per_pc51() -> None:
    # 600 r/min = 10 rev/s; deceleration 6000 r/min per 100 ms = 1000 rev/s²:
    # stops in 10 ms after 10²/(2·1000) = 0.05 rev = 209,715.2 enc.
    d = make()
    run(d, 1000, 100)
    p0 = d.position_continuous_enc
    rev_s = d.monitor().motor_speed_rpm / 60.0  # 10 rev/s (± the command's 1-pulse jitter)
    d.set_inputs(son=True, em2=False)
    assert d.state is DriveState.FORCED_STOP and not d.rd and d.warning == 0xE6 and d.alm
    run(d, 9, 100)
    assert not d.zsp
    run(d, 1, 100)
    assert d.zsp
    assert d.position_continuous_enc - p0 == pytest.approx(rev_s**2 / 2000.0 * N, abs=1e-3)
    assert rev_s**2 / 2000.0 == pytest.approx(0.05, rel=1e-5)
    assert d.monitor().cumulative_command_pls == 100_000  # pulses during forced stop ignored
    d.set_inputs(son=True, em2=True)
    assert d.state is DriveState.READY and d.droop_enc == 0
    assert wait_rd(d) == 100 and d.droop_enc == 0


# ---- parameters and state machine -------------------------------------------------------------
@pytest.mark.parametrize(
    ("name", "value", "needle"),
    [
        ("PA13", 0x0003, r"PA13=0x0003: digit 1 \(form\) 0-2"),
        ("PA13", 0x0021, r"digit 2 \(logic\) 0-1"),
        ("PA13", 0x0401, r"digit 3 \(filter\) 0-3"),
        ("PA05", 500, r"PA05=500: allowed range 1000..1000000"),
        ("PA06", 0, r"PA06=0: allowed range 1..16777215"),
        ("PA10", 70000, r"PA10=70000: allowed range 0..65535"),
        ("PA14", 2, r"PA14=2: allowed range 0..1"),
        ("PA01", 0x1002, r"PA01=0x1002: only position control"),
        ("PA21", 0x2001, r"PA21=0x2001: digit 1 \(one-touch tuning\) 0-1"),
        ("PA99", 1, r"PA99: no such parameter"),
    ],
)
def test_parameter_validation_messages(name: str, value: int, needle: str) -> None:
    d = MRJ4A(name="x")
    before = d.params
    with pytest.raises(ParameterError, match=needle):
        d.set_parameter(name, value)
    assert d.params == before


def test_parameters_only_with_the_servo_off() -> None:
    d = MRJ4A()
    d.set_parameter("PA13", 0x0001)
    d.set_parameter("pa10", 50)
    assert d.params.pa13 == 1 and d.params.pa10 == 50
    servo_on(d)
    with pytest.raises(StateError, match="servo off"):
        d.set_parameter("PA10", 10)
    with pytest.raises(ParameterError, match="PA13=0x0005"):
        DriveParams(pa13=5)


def test_state_machine_power_cycle_keeps_the_shaft() -> None:
    d = make()
    run(d, 100, 100)
    run(d, 600)
    d.power_off()
    assert d.state is DriveState.OFF and not d.alm and not d.rd and not d.zsp
    assert d.position_enc == N
    with pytest.raises(StateError, match="power-off not allowed in off"):
        d.power_off()
    with pytest.raises(StateError):
        d.set_parameter("PA10", 5)
    d.power_on()  # SON is still on at the terminal: RD after the RD delay
    assert wait_rd(d) == 100
    assert d.position_enc == N and d.monitor().cumulative_feedback_pls == 0
    assert d.monitor().cumulative_command_pls == 0


def test_pa14_reverses_the_shaft_not_the_display() -> None:
    d = make(pa14=1)
    run(d, 100, 100)
    run(d, 600)
    assert d.position_enc == -N
    assert d.monitor().cumulative_feedback_pls == N


def test_bad_dt_is_refused() -> None:
    with pytest.raises(DeviceError, match="dt_ns=0"):
        make().advance(0, IDLE, IDLE)


# ---- determinism, snapshot ------------------------------------------------------------------
def _script(d: MRJ4A, dts: list[int]) -> None:
    for k, dt in enumerate(dts):
        d.advance(dt, LineSignal((dt // 10_000) * (k % 3), False), FWD if k % 5 else REV)


def test_same_dt_sequence_is_bit_identical_and_chunking_is_close() -> None:
    a, b = make(), make()
    dts = [MS, 500_000, 2 * MS, 1_500_000] * 50
    _script(a, dts)
    _script(b, dts)
    assert a.snapshot() == b.snapshot()
    c, e = make(), make()
    for _ in range(200):
        c.advance(MS, LineSignal(80, False), FWD)
    for _ in range(400):
        e.advance(MS // 2, LineSignal(40, False), FWD)
    assert c.command_position_enc == e.command_position_enc
    assert c.position_continuous_enc == pytest.approx(
        e.position_continuous_enc, abs=200.0
    )  # < 0.0001 rev


def test_snapshot_restore_continues_identically() -> None:
    a = make()
    _script(a, [MS] * 300)
    snap = a.snapshot()
    b = MRJ4A()
    b.restore(snap)
    _script(a, [MS] * 100)
    _script(b, [MS] * 100)
    assert a.snapshot() == b.snapshot()
    with pytest.raises(StateError, match="malformed"):
        b.restore({**snap, "core": {**snap["core"], "bogus": 1}})
    assert b.snapshot() == a.snapshot()


def test_cr_rising_edge_clears_the_droop() -> None:
    d = make()
    run(d, 100, 100)
    assert d.droop_enc > 1_000_000
    d.set_inputs(son=True, cr=True)
    assert d.droop_enc == 0
    run(d, 600)
    assert abs(d.monitor().motor_speed_rpm) < 1e-3 and d.inp
    # the command stays where CR left it: 10,000 pulses sent, but the shaft stopped short
    assert 0 < d.position_enc < N and d.monitor().cumulative_command_pls == 10000
