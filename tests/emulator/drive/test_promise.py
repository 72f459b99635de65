"""MRJ4A.promise: what a moving drive says about its next intervals holds. From random
motion (a profile of pulse counts in either direction, at 0.5, 1 or 5 ms intervals), each
promise is followed by random intervals inside its conditions (the same length and sign
level, at most `cap` pulses each): every one of them leaves the outputs as they were and the
shaft inside [lo, hi]. And the promise is not vacuous: a steady move gets one of many intervals.
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.cell.field import DriveStation
from emulator.drive.motion import QUIET_MAX
from emulator.drive.mrj4a import MRJ4A, DriveParams
from emulator.signals import ZERO_STOP, ZERO_STOP_CLEAR, LineSignal
from tests.emulator.drive.test_mrj4a import FWD, MS, REV, make, run

TERMINALS = (True, True, True, True, False, False)  # SON, LSP, LSN, EM2 closed; RES, CR off
_SEGMENT = st.tuples(st.booleans(), st.integers(0, 150), st.integers(1, 60))  # sign, pulses, n


def _check_promises(d: MRJ4A, dt: int, data: st.DataObject, rounds: int) -> int:
    """Take the drive's promise, follow it with random intervals inside its conditions and
    check each; `rounds` times. Returns how many intervals were covered by a promise."""
    covered = 0
    for _ in range(rounds):
        quiet, cap, lo, hi, step = d.promise()
        if not quiet:
            return covered
        start = d.position_enc
        assert lo <= start <= hi
        core = d.snapshot()["core"]
        sign = LineSignal(0, core["np_level"])
        outputs = d.outputs()
        n = data.draw(st.integers(1, quiet), label="intervals")
        for m in range(1, n + 1):
            pulses = data.draw(st.integers(0, cap), label="pulses")
            stop = data.draw(st.sampled_from([0, 0, ZERO_STOP, ZERO_STOP_CLEAR]), label="zero stop")
            # a zero stop (an armed DSZR) changes nothing where no Z phase is met
            DriveStation(d).interval(dt, TERMINALS, LineSignal(pulses, False, stop), sign)
            assert d.outputs() == outputs
            assert lo <= d.position_enc <= hi
            moved = d.position_enc - start  # within m steps, in the step's direction
            assert (0 <= moved <= m * step) if step > 0 else (m * step <= moved <= 0)
        covered += n
    return covered


@settings(max_examples=150, deadline=None)
@given(
    profile=st.lists(_SEGMENT, min_size=1, max_size=5),
    dt=st.sampled_from([MS // 2, MS, 5 * MS]),
    data=st.data(),
)
def test_a_promise_holds_for_every_interval_it_covers(
    profile: list[tuple[bool, int, int]], dt: int, data: st.DataObject
) -> None:
    d = make()
    for forward, pulses, n in profile:
        sign = FWD if forward else REV
        for _ in range(n):
            d.advance(dt, LineSignal(pulses * dt // MS, False), sign)
        _check_promises(d, dt, data, rounds=3)


def test_a_steady_move_is_mostly_promised_and_a_stop_ends_it_within_the_promise() -> None:
    # 50 kHz (50 pulses per 1 ms interval): the droop settles near v/Kp = 50·419.43/37 ≈
    # 566,800 enc, INP is OFF for far longer than QUIET_MAX intervals; the Z phase comes
    # every 4,194,304 / 20,971 ≈ 200 intervals, so most promises are long ones.
    d = make()
    run(d, 200, pulses=50)
    lengths = []
    for _ in range(300):
        quiet, cap, lo, hi, _ = d.promise()
        lengths.append(quiet)
        assert quiet == 0 or (cap >= 50 and lo <= d.position_enc <= hi)
        d.advance(MS, LineSignal(50, False), FWD)
    assert sum(q > QUIET_MAX // 2 for q in lengths) > len(lengths) // 2
    # a stop: the command holds still, the drive settles into INP, then rests: every
    # promise made on the way holds for intervals with no pulse at all
    for _ in range(600):
        quiet, cap, lo, hi, _ = d.promise()
        outputs = d.outputs()
        d.advance(MS, LineSignal(0, False), FWD)
        if quiet:
            assert d.outputs() == outputs and lo <= d.position_enc <= hi
    assert d.at_rest()
    # at rest, no promise that the rest rule would not give already: at most a still command
    assert d.promise()[1] == 0


def test_no_promise_where_the_drive_does_not_follow_freely() -> None:
    d = make()
    run(d, 100, pulses=40)
    assert d.promise()[0] > 0
    d.set_inputs(son=True, lsp=False)  # a stroke end open
    assert d.promise()[0] == 0
    d.set_inputs(son=True, em2=False)  # forced stop
    assert d.promise()[0] == 0
    trains = make(pa13=0x0000)  # forward/reverse pulse trains: no direction from a level
    for _ in range(100):
        trains.advance(MS, LineSignal(40, False), LineSignal(0, False))
    assert trains.promise()[0] == 0
    assert MRJ4A(DriveParams(pa13=0x0001)).promise()[0] == 0  # servo off
