"""Signals that pass between devices over one interval of virtual time.

A pulse line at up to 100 kHz cannot be simulated edge by edge at many times real time, so a
line is summarised per interval: how many complete pulses it carried, and the level it rests
at. A change of rest level between two intervals is itself an edge, and a receiver that counts
edges on that line (a drive set for forward/reverse pulse trains) sees it, as the real input
would. "ON" means the output transistor conducts (the input's photocoupler is lit).
"""

from __future__ import annotations

from dataclasses import dataclass

# A pulse generator waiting for an interrupt-timed zero signal (DSZR's zero-phase input
# X000-X007, the FX2N-1PG's PG0: docs/hardware.md#positioning-instructions) stops within the
# interval, at the moment the receiving drive's Z phase is reached; the line says so, because
# only the drive knows when that is (`MRJ4A.advance_to_zero_stop`). ZERO_STOP_CLEAR: the clear
# signal (CR) rises at that moment too.
ZERO_STOP = 1
ZERO_STOP_CLEAR = 2


@dataclass(frozen=True, slots=True)
class LineSignal:
    """What one digital line did over an interval: `pulses` complete ON-OFF pulses, and the
    level it rests at (a pulse line rests OFF; a sign line rests at its level). `zero_stop`
    (ZERO_STOP, ZERO_STOP_CLEAR, 0 = none): the pulses end at the receiving drive's first
    Z-phase entry in the interval, if there is one."""

    pulses: int = 0
    level: bool = False
    zero_stop: int = 0


IDLE = LineSignal()
