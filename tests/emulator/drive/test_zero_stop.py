"""The zero stop: a pulse train that ends at the drive's own Z phase inside the interval (an
interrupt-timed zero signal: DSZR's X000-X007, the 1PG's PG0; emulator/signals.py).

A drive creeps toward the Z phase at 0 (window [0, 1) encoder pulses) at 1 kHz (1 command
pulse per ms, 10,000 per revolution: 419.43 encoder pulses each), lagging the command by
v/Kp = 419,430 / 37 = 11,336 encoder pulses. With the clear signal the droop is dropped where
the shaft enters the window, so it stands at its upper edge, 1 encoder pulse, whatever the
interval length; without it, it runs on to the last command pulse it was given.
"""

from __future__ import annotations

import pytest

from emulator.drive.mrj4a import MRJ4A, DriveParams
from emulator.signals import ZERO_STOP, ZERO_STOP_CLEAR, LineSignal

MS = 1_000_000
REV = LineSignal(0, False)  # sign OFF: reverse (pulse + sign, positive logic)
START_ENC = 60_000  # above the Z phase at 0, past the next one down only after 0


def creep_to_zero(dt_ns: int, mode: int) -> tuple[MRJ4A, int, int]:
    """Creep down at 1 kHz in intervals of dt_ns, every line armed; returns the drive, the
    interval count until OP and the command pulses sent."""
    d = MRJ4A(DriveParams(pa13=0x0001, pa05=10_000))
    d.place_shaft(START_ENC)
    d.set_inputs(son=True)
    sent, t = 0, 0
    for k in range(1, 1_000_000):
        pulses = (t + dt_ns) // MS - t // MS  # 1 kHz: a pulse at every whole ms
        t += dt_ns
        sent += pulses
        d.advance_to_zero_stop(dt_ns, LineSignal(pulses, False, mode), LineSignal(0, False, mode))
        if d.op:
            return d, k, sent
    raise AssertionError("no Z phase")


def settle(d: MRJ4A) -> None:
    for _ in range(300):
        d.advance(MS, LineSignal(), REV)


@pytest.mark.parametrize("dt_ns", [500_000, 1_000_000, 5_000_000, 10_000_000])
def test_with_the_clear_signal_the_shaft_stops_at_the_z_phase_whatever_the_interval(
    dt_ns: int,
) -> None:
    d, _, _ = creep_to_zero(dt_ns, ZERO_STOP_CLEAR)
    settle(d)
    assert d.position_enc in (0, 1)  # the window's edge, to the encoder pulse
    assert d.droop_enc == 0


def test_the_stop_lands_inside_the_interval_not_at_its_end() -> None:
    # at 10 ms intervals a scan-sampled stop would leave the shaft up to 10 pulses of creep
    # (4,194 encoder pulses) plus the droop further on; the interrupt stop does not
    coarse, _, _ = creep_to_zero(10_000_000, ZERO_STOP_CLEAR)
    fine, _, _ = creep_to_zero(500_000, ZERO_STOP_CLEAR)
    settle(coarse)
    settle(fine)
    assert abs(coarse.position_enc - fine.position_enc) <= 1


def test_without_the_clear_signal_the_shaft_runs_on_to_the_pulses_it_was_given() -> None:
    d, _, _ = creep_to_zero(1_000_000, ZERO_STOP)
    taken = d.monitor().cumulative_command_pls  # reverse: negative
    settle(d)
    assert d.droop_enc == 0
    assert d.position_enc == START_ENC + taken * 4_194_304 // 10_000
    # it ran on past the Z phase by about the droop at creep (11,336 encoder pulses)
    assert -12_000 < d.position_enc < -10_000


def test_an_armed_line_far_from_the_z_phase_is_an_ordinary_interval() -> None:
    a = MRJ4A(DriveParams(pa13=0x0001, pa05=10_000))
    b = MRJ4A(DriveParams(pa13=0x0001, pa05=10_000))
    for d in (a, b):
        d.place_shaft(START_ENC)
        d.set_inputs(son=True)
    for _ in range(200):  # far from a Z phase: the prediction finds no entry
        a.advance(MS, LineSignal(1, False), REV)
        b.advance_to_zero_stop(MS, LineSignal(1, False, ZERO_STOP_CLEAR), REV)
        if a.op:
            break
        assert a.snapshot() == b.snapshot()
