"""MR-J4-A public surface: the names emulator.drive.mrj4a re-exports from its part modules,
place_shaft(), and the read-only position_continuous_enc.

Expected values are derived by hand in the comments (pa05 = 10000: 4,194,304 / 10,000 =
419.4304 encoder pulses per command pulse; first-order loop, docs/drive.md).
"""

from __future__ import annotations

import math

import pytest

import emulator.drive.mrj4a as mrj4a
from cellspec.errors import StateError
from emulator.drive import lines as mrj4a_lines
from emulator.drive import params as mrj4a_params
from emulator.drive import state as mrj4a_state
from emulator.drive.mrj4a import MRJ4A, DriveParams, DriveState
from emulator.signals import LineSignal
from tests.helpers.drive import servo_on

N = 4_194_304  # encoder pulses per revolution
MS = 1_000_000  # ns
KP = 37.0
FWD = LineSignal(0, True)  # sign line ON = forward (pulse + sign, positive logic)

# The public names emulator.drive.mrj4a had before it was split (callers import them from there).
PUBLIC_BEFORE_SPLIT = {
    "ENCODER_PULSES_PER_REV": mrj4a_params,
    "GEAR_RATIO_MIN": mrj4a_params,
    "GEAR_RATIO_MAX": mrj4a_params,
    "GEAR_TERM_MAX": mrj4a_params,
    "Z_PHASE_WIDTH_ENC": mrj4a_params,
    "AL_COMMAND_FREQUENCY": mrj4a_params,
    "AL_ERROR_EXCESSIVE": mrj4a_params,
    "AL_PARAMETER": mrj4a_params,
    "WARN_FORCED_STOP": mrj4a_params,
    "WARN_STROKE_END": mrj4a_params,
    "DriveParams": mrj4a_params,
    "FILTER_LIMIT_PPS": mrj4a_lines,
    "decode_lines": mrj4a_lines,
    "DriveMonitor": mrj4a_state,
    "DriveState": mrj4a_state,
    "DriveEvent": mrj4a_state,
    "TRANSITIONS": mrj4a_state,
    "DriveInputs": mrj4a_state,
    "DriveCore": mrj4a_state,
}


@pytest.mark.parametrize("name", sorted(PUBLIC_BEFORE_SPLIT))
def test_old_public_names_are_reexported_from_their_home(name: str) -> None:
    assert name in mrj4a.__all__
    assert getattr(mrj4a, name) is getattr(PUBLIC_BEFORE_SPLIT[name], name)


def test_reexported_values_are_the_manual_ones() -> None:
    assert mrj4a.ENCODER_PULSES_PER_REV == 2**22  # 22-bit encoder
    assert mrj4a.FILTER_LIMIT_PPS == (4_000_000, 1_000_000, 500_000, 200_000)  # PA13 digit 3
    assert (mrj4a.AL_COMMAND_FREQUENCY, mrj4a.AL_ERROR_EXCESSIVE) == (0x35, 0x52)
    assert (mrj4a.WARN_FORCED_STOP, mrj4a.WARN_STROKE_END) == (0xE6, 0x99)


def test_place_shaft_with_the_servo_off_then_servo_on_holds_there() -> None:
    d = MRJ4A(DriveParams(pa13=0x0001, pa05=10000))
    assert d.state is DriveState.READY
    d.place_shaft(5 * N + 7)
    assert d.position_enc == 5 * N + 7 and d.position_continuous_enc == 5 * N + 7.0
    assert d.command_position_enc == 5 * N + 7 and d.droop_enc == 0
    m = d.monitor()
    assert m.cumulative_feedback_pls == 0 and m.position_within_rev_pls == 7
    servo_on(d)  # RD after the RD delay: the shaft stays put meanwhile
    d.advance(MS, LineSignal(), FWD)  # nothing sent: the shaft stays put, no jump
    assert d.position_enc == 5 * N + 7 and d.inp
    d.advance(MS, LineSignal(10, False), FWD)  # 10 × 419.4304 = 4194.304 → 4194 whole enc
    assert d.command_position_enc == 5 * N + 7 + 4194


def test_place_shaft_refused_with_the_servo_on_and_nothing_moves() -> None:
    d = servo_on(MRJ4A(DriveParams(pa13=0x0001, pa05=10000)))
    d.advance(MS, LineSignal(100, False), FWD)
    before = d.snapshot()
    with pytest.raises(StateError, match="place_shaft: the servo is on"):
        d.place_shaft(123)
    assert d.snapshot() == before


def test_position_continuous_enc_is_the_unrounded_loop_position() -> None:
    # 100 pulses in 1 ms: the command moves floor(100 × 419.4304) = 41,943 enc at
    # v = 41,943,000 enc/s; from rest the droop is e(t) = v/Kp·(1 − e^(−Kp·t)), so the shaft
    # stands at v·t − e(t) after t = 1 ms (well below the speed limit).
    d = servo_on(MRJ4A(DriveParams(pa13=0x0001, pa05=10000)))
    d.advance(MS, LineSignal(100, False), FWD)
    v, t = 41_943 / 1e-3, 1e-3
    expected = v * t - v / KP * (1.0 - math.exp(-KP * t))  # ≈ 766.2 enc
    assert d.position_continuous_enc == pytest.approx(expected, rel=1e-9)
    assert d.position_enc == math.floor(expected + 0.5)  # position_enc rounds half up
    with pytest.raises(AttributeError):
        d.position_continuous_enc = 0.0  # type: ignore[misc]
