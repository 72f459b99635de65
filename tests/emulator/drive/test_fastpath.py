"""MR-J4-A speed-shaped paths: outputs() with its caches (the tuple advance() leaves, the
servo-locked-at-rest shortcut) always equals the outputs worked out from the drive's state, and
OP sees a Z-phase crossed inside one interval. (advance() itself calls the reference functions;
test_recording.py holds its behaviour against a frozen recording.)

Expected values are derived by hand in the comments (pa05 = 10000: 419.4304 encoder pulses per
command pulse; INP range PA10 = 100 command pulses = 41,943.04 encoder pulses).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.drive.mrj4a import MRJ4A, DriveParams, DriveState
from emulator.signals import LineSignal
from tests.emulator.drive.test_mrj4a import FWD, MS, REV, N, make, run  # the same set-up
from tests.helpers.drive import wait_rd

IDLE = LineSignal()


@pytest.mark.parametrize("rev", [10, -10])  # also below 0: the reversal point is a position
def test_op_sees_a_z_phase_passed_and_left_again_within_one_interval(rev: int) -> None:
    # From rest at S = 10·N + 950: 100 reverse pulses in 1 ms (command −41,943 enc) move the
    # shaft by −41,943·(1 − (1 − e^−0.037)/0.037) ≈ −766 enc, still going down (droop
    # ≈ −41,177). Then 200 forward pulses (+83,886 enc): the droop crosses 0 at
    # t = ln((e0 − v/Kp)/(−v/Kp))/Kp ≈ 0.49 ms, where the shaft stands ≈ 1,136 enc below S
    # (10·N − 186), and it ends ≈ 10·N + 221: both ends clear of the Z-phase at 10·N, the
    # way between crosses it twice. The same 10 revolutions below 0 (z = −10·N).
    z = rev * N
    d = MRJ4A(DriveParams(pa13=0x0001, pa05=10000))
    d.place_shaft(z + 950)
    d.set_inputs(son=True)
    wait_rd(d)
    d.advance(MS, LineSignal(100, False), REV)
    assert not d.op and z + 150 < d.position_enc < z + 220  # ≈ S − 766
    d.advance(MS, LineSignal(200, False), FWD)
    assert z + 150 < d.position_enc < z + 300  # ≈ z + 221
    assert d.op and d.outputs()[0]


def test_outputs_by_state() -> None:
    d = make()
    d.advance(MS, IDLE, FWD)  # at rest at 0: sitting on the Z-phase of revolution 0
    assert d.outputs() == (True, True, True, True)
    run(d, 1, 150)  # command 150 × 419.4304 → 62,914 enc; droop after 1 ms ≈ 62,914 ×
    # (1 − e^−0.037)/0.037 ≈ 61,770 enc > 41,943 (PA10): not in position; shaft past Z
    assert d.outputs() == (True, False, True, True)  # OP: the span [0, p1] touches 0
    run(d, 300)  # droop × e^(−37 × 0.3) ≈ 0.9 enc: in position
    assert d.outputs() == (False, True, True, True)
    d.set_inputs(son=False)  # READY: RD off, INP off, ALM on (no alarm)
    assert d.outputs() == (False, False, True, False)
    d.power_off()  # unpowered: every output off
    assert d.outputs() == (False, False, False, False)


def test_at_rest_repeats_change_nothing_and_writes_drop_the_cache() -> None:
    d = make()
    run(d, 1, 10)  # 10 pulses → floor(4,194.304) = 4,194 enc; droop after 1 ms ≈ 4,118 enc
    run(d, 600)  # × e^(−37 × 0.6) ≈ 2e−10 × 4,118 < 1e−3 enc: settled, at rest exactly
    snap = d.snapshot()
    assert d.outputs() == (False, True, True, True)  # at 4,194: not on a Z-phase
    run(d, 50)  # servo-locked at rest: nothing changes
    assert d.snapshot() == snap
    d.set_inputs(son=True, cr=True)  # CR at rest: droop already 0, outputs unchanged
    assert d.outputs() == (False, True, True, True)
    d.set_inputs(son=False)  # a write with no advance after it: RD and INP drop at once
    assert d.outputs() == (False, False, True, False)
    assert (d.op, d.inp, d.alm, d.rd) == (False, False, True, False)
    d.place_shaft(3 * N)  # servo off: the shaft moved onto a Z-phase
    d.set_inputs(son=True)
    wait_rd(d)
    d.advance(MS, IDLE, FWD)
    assert d.outputs() == (True, True, True, True)
    d.set_blocked(True)  # locked at rest: the same outputs, and still exact after
    run(d, 3)
    assert d.outputs() == (True, True, True, True)
    d.set_inputs(son=True, em2=False)  # EM2 open: forced stop, RD off
    assert d.outputs() == (True, False, True, False)


def test_restore_drops_the_cache() -> None:
    d = make()
    d.set_inputs(son=False)
    off = d.snapshot()  # servo off at 0
    d.set_inputs(son=True)
    wait_rd(d)
    assert d.outputs()[3] is True
    d.restore(off)
    assert d.outputs() == (True, False, True, False)  # servo off, resting on the Z-phase at 0


OPS = st.lists(
    st.one_of(
        st.tuples(st.just("advance"), st.integers(-300, 300), st.booleans()),
        st.tuples(st.just("quiet"), st.integers(1, 30), st.booleans()),
        st.tuples(st.just("inputs"), st.integers(0, 63), st.booleans()),
        st.tuples(st.just("blocked"), st.integers(0, 1), st.booleans()),
        st.tuples(st.just("power"), st.integers(0, 1), st.booleans()),
    ),
    max_size=60,
)


@settings(max_examples=80, deadline=None)
@given(OPS)
def test_outputs_always_equal_the_state_worked_out_afresh(ops: list[tuple[str, int, bool]]) -> None:
    d = make(pc43=1)  # 1 rev error excessive: AL.52 within reach; > 200 pulses: AL.35
    for op, n, read in ops:
        if op == "advance":
            d.advance(MS, LineSignal(abs(n), False), FWD if n >= 0 else REV)
        elif op == "quiet":
            run(d, n)
        elif op == "inputs":
            b = [bool(n >> k & 1) for k in range(6)]
            d.set_inputs(son=b[0] or b[1], lsp=b[2] or b[1], lsn=b[3] or b[1], res=b[4], cr=b[5])
        elif op == "blocked":
            d.set_blocked(bool(n))
        elif n and d.state is not DriveState.OFF:
            d.power_off()
        elif not n and d.state is DriveState.OFF:
            d.power_on()
        if read:
            d.outputs()  # (fills the cache the next reads use)
        fresh = MRJ4A()
        fresh.restore(d.snapshot())  # a drive with no cache: works the outputs out
        expected = fresh.outputs()
        assert d.outputs() == expected == (d.op, d.inp, d.alm, d.rd)
        s = d.snapshot()["core"]  # and by hand from the state (PA10 = 100, CMX/CDV = N/10000)
        droop = d.command_position_enc - math.floor(s["position_f"] + 0.5)
        servo_on = s["state"] == "servo-on"
        assert expected[1] == (servo_on and abs(droop) * 10000 <= 100 * N)
        assert expected[2] == (s["state"] != "off" and s["alarm"] is None)
        assert expected[3] == servo_on and expected[0] == s["op"]
