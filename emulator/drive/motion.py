"""MR-J4-A shaft motion: the closed-form integrals advance() uses (docs/drive.md "Gear and
position loop"), and the bounds on them that quiet_intervals() draws. Pure functions of
numbers, except coast(), which updates the core it is given.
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


QUIET_MAX = 64
"""The most intervals a promise (quiet_intervals) covers: the field link's master then asks
again (docs/services.md, "Answers known in advance"), so a remote mechanics lags its drives by
at most this many intervals."""
_MARGIN_ENC = 2.0  # rounding: the integer command, position_enc's rounding, the rest snap
_SNAP_MARGIN_ENC = 2e-3  # a still command: twice the rest snap (mrj4a _REST_SNAP_ENC)


def quiet_intervals(
    u0: float,
    p0: float,
    dc: int,
    t: float,
    kp: float,
    wmax: float,
    vc: float,
    inp_on: bool,
    inp_limit_enc: float,
    alarm_enc: float,
) -> tuple[int, float, float]:
    """How many further intervals of t seconds a servo-on drive's OP (now OFF), INP and ALM
    cannot change, how far its shaft can travel in them, and at most how far per interval,
    while its command moves in the direction dc (+1/-1, shaft sense) at any rate from 0 to
    vc enc/s (vc 0: the command stands). u0: the droop in that direction, (command - shaft) *
    dc, enc; p0: the shaft (float, enc). (0, 0.0, 0.0): none.

    The bounds, from follow()'s first-order loop u' = v*dc - kp*u (unsaturated) with
    v*dc in [0, vc]: u(t) >= u0*E (E = exp(-kp*t)), so u stays > 0 and the shaft moves only
    in dc; u(t) <= U(t) = vc/kp + (u0 - vc/kp)*E, the droop under the fastest command, so it
    stays below max(u0, U) (below the saturation and AL.52 levels, or nothing is promised)
    and the shaft travels at most vc*t + (u0 - vc/kp)*(1 - E). INP OFF holds while the lowest
    droop stays above the in-position range, INP ON while the highest stays inside it, OP OFF
    while the farthest travel does not reach the next Z-phase window ahead (z_window_hit's
    windows). With a still command the motion is exact: only the rest snap is allowed for."""
    if u0 < 0.0 or t <= 0.0:
        return 0, 0.0, 0.0
    n = ENCODER_PULSES_PER_REV
    k = math.floor(p0 / n)
    ahead = (k + 1) * n - p0 if dc > 0 else p0 - (k * n + Z_PHASE_WIDTH_ENC)
    u_ss = vc / kp
    op_margin = _MARGIN_ENC if vc else _SNAP_MARGIN_ENC
    inp_lo = inp_limit_enc + 0.5 + _MARGIN_ENC  # INP OFF: the droop stays above this
    inp_hi = inp_limit_enc - 0.5 - _MARGIN_ENC  # INP ON: and below this
    if (u0 > inp_hi) if inp_on else (u0 <= inp_lo):
        return 0, 0.0, 0.0

    def travel(m: int) -> float | None:
        """The farthest travel in m intervals if the outputs hold that long, else None."""
        e = math.exp(-kp * m * t)
        u_top = max(u0, u_ss + (u0 - u_ss) * e) + _MARGIN_ENC
        if kp * u_top >= wmax or u_top >= alarm_enc:
            return None
        if (u_top - _MARGIN_ENC > inp_hi) if inp_on else (u0 * e <= inp_lo):
            return None
        far = vc * m * t + (u0 - u_ss) * (1.0 - e)
        return far if far + op_margin < ahead else None

    best, far = 0, None  # the largest m with travel(m) not None (it only gets harder)
    lo, hi = 1, QUIET_MAX
    while lo <= hi:
        mid = (lo + hi) // 2
        reach = travel(mid)
        if reach is None:
            hi = mid - 1
        else:
            best, far, lo = mid, reach, mid + 1
    if far is None:
        return 0, 0.0, 0.0
    # the travel's growth, t*(vc + (kp*u0 - vc)*E), never exceeds t*max(vc, kp*u0): the
    # travel in the first m intervals is at most m times that
    return best, far + _MARGIN_ENC, t * max(vc, kp * u0)
