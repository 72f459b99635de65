"""Catalogue limits of the real parts, each once, with its source tag (docs/hardware.md).

Tags: M = a Mitsubishi manual page, S = the seed paper, R = recalled (no manual page at hand;
behaviour chosen and documented, configurable where it matters). The device models, the
register contract and the HMI's planner all read these names, so one correction fixes all.
"""

from __future__ import annotations

# ---- FX3U built-in positioning (docs/hardware.md#fx3u-positioning) ----
# DRVI amount / DRVA target and the current-value registers: ±999,999 pulses (R).
FX3U_POSITION_LIMIT_PLS = 999_999
# DRVI/DRVA/DSZR output frequency: 10 Hz (R) to 100 kHz (transistor main unit, S).
FX3U_FREQ_MIN_HZ = 10
FX3U_FREQ_MAX_HZ = 100_000

# ---- FX2N-1PG pulse unit (docs/hardware.md#fx2n-1pg) ----
# One output, 10 Hz (R) to 100 kHz (S: the paper); addresses ±999,999 pulses (R).
FX2N_1PG_FREQ_MIN_HZ = 10
FX2N_1PG_FREQ_MAX_HZ = 100_000
FX2N_1PG_ADDRESS_LIMIT_PLS = 999_999

# ---- MR-J4-A servo amplifier (docs/hardware.md#mr-j4-a) ----
# PA05 command pulses per revolution, 1000..1,000,000 (R).
MRJ4_PA05_MIN = 1_000
MRJ4_PA05_MAX = 1_000_000
