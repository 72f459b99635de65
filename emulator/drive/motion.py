"""MR-J4-A shaft motion: the closed-form integrals advance() uses (docs/drive.md "Gear and
position loop"). Pure functions of numbers, except coast(), which updates the core it is given.
"""

from __future__ import annotations

import math

from emulator.drive.params import ENCODER_PULSES_PER_REV, Z_PHASE_WIDTH_ENC
from emulator.drive.state import DriveCore


def follow(e: float, v: float, t: float, kp: float, wmax: float) -> tuple[float, float, float]:
    """First-order follower (shaft speed = Kp × droop, limited to ±wmax) of a command moving
    at v for t seconds, integrated in closed form. Returns (droop at t, shaft speed at t,
    time the shaft reverses or -1)."""
    elim = wmax / kp
    t0 = 0.0
    if abs(e) > elim:  # saturated: the shaft runs at full speed toward the command
        sg = 1.0 if e > 0 else -1.0
        rate = v - sg * wmax
        if rate * sg >= 0 or (abs(e) - elim) >= -rate * sg * t:
            return e + rate * t, sg * wmax, -1.0
        t0 = (abs(e) - elim) / (-rate * sg)
        e, t = sg * elim, t - t0
    ess = v / kp  # steady-state droop v/Kp
    turn = -1.0
    if e * ess < 0:
        t_cross = math.log((e - ess) / -ess) / kp
        if t_cross < t:
            turn = t0 + t_cross
    if abs(ess) > elim:  # the command outruns the motor: saturates when droop hits elim
        sg = 1.0 if ess > 0 else -1.0
        t_sat = math.log((e - ess) / (sg * elim - ess)) / kp
        if t_sat < t:
            return sg * elim + (v - sg * wmax) * (t - t_sat), sg * wmax, turn
    e1 = ess + (e - ess) * math.exp(-kp * t)
    return e1, kp * e1, turn


def z_window_hit(lo: float, hi: float) -> bool:
    """True if [lo, hi] touches a Z-phase window [k·N, k·N + width) (one per revolution)."""
    k = math.floor(hi / ENCODER_PULSES_PER_REV)
    return k * ENCODER_PULSES_PER_REV + Z_PHASE_WIDTH_ENC > lo


def z_entry(p0: float, c0: float, v: float, t: float, kp: float, wmax: float) -> float | None:
    """The first time in (0, t] at which the shaft, at p0 and following (`follow`) a command
    that starts at c0 and moves at v, touches a Z-phase window it was not in at the start; None
    if it reaches none in the interval. The swept span is the one advance() tests for OP;
    bisection to well under a nanosecond."""
    e0 = c0 - p0
    if z_window_hit(p0, p0):
        return None  # already in a window: no entry (the signal is ON already)

    def touched(tau: float) -> bool:
        e1, _, turn = follow(e0, v, tau, kp, wmax)
        p1 = c0 + v * tau - e1
        lo, hi = (p0, p1) if p0 <= p1 else (p1, p0)
        if turn >= 0.0:
            turn_pos = c0 + v * turn
            lo, hi = min(lo, turn_pos), max(hi, turn_pos)
        return z_window_hit(lo, hi)

    if not touched(t):
        return None
    lo_t, hi_t = 0.0, t
    for _ in range(48):  # t ≤ 0.1 s: 0.1 / 2^48 s is far below a nanosecond
        mid = (lo_t + hi_t) / 2.0
        if touched(mid):
            hi_t = mid
        else:
            lo_t = mid
    return hi_t


def coast(s: DriveCore, t: float, p0: float, decel_enc_s2: float) -> float:
    """Servo off: the shaft decelerates at max speed / PC51 to a stop (docs/drive.md).
    Updates s.speed_enc_s and s.position_f; returns the position after t seconds."""
    w = s.speed_enc_s
    if s.blocked or w == 0.0:
        s.speed_enc_s = 0.0
        return p0
    a = decel_enc_s2
    t_stop = abs(w) / a
    if t_stop <= t:
        s.speed_enc_s = 0.0
        p1 = p0 + w * t_stop / 2.0
    else:
        dw = a * t if w > 0 else -a * t
        p1 = p0 + (w - dw / 2.0) * t
        s.speed_enc_s = w - dw
    s.position_f = p1
    return p1
