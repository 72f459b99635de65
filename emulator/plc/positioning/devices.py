"""The FX3U built-in positioning's special devices, defaults and operand ranges, as data.

One table for everything that names a D8340-D8369 / M8338-M8369 device
(docs/hardware.md#fx3u-positioning):
`emulator.plc.positioning.outputs`, the DSZR and PLSV sequences and
the CPU's power-on code all read it from here, so a default or an offset is written once.

Y000's block is D8340-D8349 / M8340-M8349; Y001 is +10, Y002 +20.
"""

from __future__ import annotations

from cellspec.devices import s32_to_words, to_s16
from cellspec.hardware import FX3U_FREQ_MAX_HZ, FX3U_FREQ_MIN_HZ, FX3U_POSITION_LIMIT_PLS
from emulator.plc.devices import DeviceMemory
from emulator.profile import Ramp

CHANNELS = 3  # Y000, Y001, Y002 (Y003 needs an adapter: not modelled)
D_BASE = 8340  # Y000's block; Y001 is +10, Y002 +20 (docs/hardware.md#fx3u-positioning)
M_BASE = 8340
CHANNEL_STRIDE = 10

# Offsets in a channel's D block (docs/hardware.md#fx3u-positioning table).
D_CURRENT = 0  # D8340 (L), D8341 (H): current value, pulses, 32-bit signed
D_BIAS = 2  # D8342: bias speed, Hz
D_MAX = 3  # D8343 (L), D8344 (H): maximum speed, Hz
D_CREEP = 5  # D8345: creep speed (DSZR), Hz
D_ZERO_RETURN = 6  # D8346 (L), D8347 (H): zero-return speed (DSZR), Hz
D_ACCEL = 8  # D8348: acceleration time, ms
D_DECEL = 9  # D8349: deceleration time, ms

# Offsets in a channel's M block (docs/hardware.md#fx3u-positioning table).
M_BUSY = 0  # M8340: pulse output monitor, ON while the channel is in use (R)
M_CLEAR_ENABLE = 1  # M8341: clear-signal output enable (S): DSZR pulses CLEAR_Y_BASE + channel
# The clear signal (DSZR's CR output to the drive): Y004 for Y000, Y005 for Y001, Y006 for
# Y002 (FX3U default assignment, S), ON for 20 ms from the zero-return stop (R).
CLEAR_Y_BASE = 4
CLEAR_PULSE_NS = 20_000_000
M_ZERO_RETURN_FORWARD = 2  # M8342: zero-return direction, ON = forward (S/R)
M_FORWARD_LIMIT = 3  # M8343
M_REVERSE_LIMIT = 4  # M8344
M_DOG_REVERSE = 5  # M8345: DOG logic reverse (R)
M_ZERO_REVERSE = 6  # M8346: zero signal logic reverse (R)
M_ACTIVE = 8  # M8348: positioning instruction active (R; not for PLSY)
M_STOP = 9  # M8349: pulse output stop command, immediate stop (R)

# M8338, one flag for all channels: PLSV acceleration/deceleration operation (R). OFF (the
# power-on state): PLSV changes speed at once; ON at PLSV's start: it ramps with D8342-D8349.
M_PLSV_RAMP = 8338

# Power-on defaults (docs/hardware.md#fx3u-positioning; tags as listed there).
DEFAULT_BIAS_HZ = 0  # S (number R)
DEFAULT_MAX_HZ = 100_000  # S (default R)
DEFAULT_CREEP_HZ = 1_000  # R
DEFAULT_ZERO_RETURN_HZ = 50_000  # R
DEFAULT_ACCEL_MS = 100  # S
DEFAULT_DECEL_MS = 100  # R

# The same defaults as one table: offset in a channel's D block -> value. D_MAX and
# D_ZERO_RETURN are 32-bit (low word at the offset, high word at offset + 1,
# docs/hardware.md#fx3u-positioning M);
# the others are 16-bit. POSITIONING_DEFAULT_WORDS spells it out word by word.
POSITIONING_DEFAULTS: dict[int, int] = {
    D_BIAS: DEFAULT_BIAS_HZ,
    D_MAX: DEFAULT_MAX_HZ,
    D_CREEP: DEFAULT_CREEP_HZ,
    D_ZERO_RETURN: DEFAULT_ZERO_RETURN_HZ,
    D_ACCEL: DEFAULT_ACCEL_MS,
    D_DECEL: DEFAULT_DECEL_MS,
}
POSITIONING_WIDE_OFFSETS = frozenset({D_MAX, D_ZERO_RETURN})


def _default_words() -> dict[int, int]:
    words: dict[int, int] = {}
    for ch in range(CHANNELS):
        base = D_BASE + CHANNEL_STRIDE * ch
        for offset, value in POSITIONING_DEFAULTS.items():
            low, high = s32_to_words(value)
            words[base + offset] = low
            if offset in POSITIONING_WIDE_OFFSETS:
                words[base + offset + 1] = high
    return words


# Absolute D register number -> 16-bit word (unsigned) for all three channels, e.g.
# {8342: 0, 8343: 0x86A0, 8344: 0x0001, ...}: what power-on writes.
POSITIONING_DEFAULT_WORDS: dict[int, int] = _default_words()

# Operand ranges (R): out of range is an abnormal end (M8329) with no pulses.
MIN_FREQ_HZ = FX3U_FREQ_MIN_HZ  # DRVI/DRVA/DSZR speeds
MAX_FREQ_HZ = FX3U_FREQ_MAX_HZ
PLSY_MIN_FREQ_HZ = 1  # R: PLSY accepts any positive frequency up to MAX_FREQ_HZ
PLSV_MAX_SPEED_HZ = (
    FX3U_FREQ_MAX_HZ  # R: PLSV |speed| 1..100,000 Hz, 0 = stop; beyond: abnormal end
)
MAX_TARGET_PLS = FX3U_POSITION_LIMIT_PLS  # DRVI amount / DRVA target
# Ramp ranges (docs/hardware.md#positioning-instructions, R moderate): D8348/D8349 50-5000 ms,
# bias at most a tenth of the maximum speed. Outside, the value is clamped into the range (R,
# the choice here): 0 ms does not give an instant step. A negative bias is an abnormal end.
RAMP_TIME_MIN_MS = 50
RAMP_TIME_MAX_MS = 5000
BIAS_MAX_FRACTION = 10  # bias <= max speed // 10


def d_block(channel: int) -> int:
    """First D register of a channel's block (D8340 for Y000)."""
    return D_BASE + CHANNEL_STRIDE * channel


def m_block(channel: int) -> int:
    """First M relay of a channel's block (M8340 for Y000)."""
    return M_BASE + CHANNEL_STRIDE * channel


def read_ramp(memory: DeviceMemory, channel: int) -> Ramp | None:
    """The channel's bias, max speed and accel/decel times as a `Ramp`, the times and the bias
    clamped into their ranges (RAMP_TIME_MIN_MS..RAMP_TIME_MAX_MS, bias <= max // 10); None
    when the max speed is out of range or the bias negative (the instruction then ends
    abnormally, M8329)."""
    d = d_block(channel)
    max_hz = memory.get_s32("D", d + D_MAX)
    bias_hz = to_s16(memory.d[d + D_BIAS])
    if not MIN_FREQ_HZ <= max_hz <= MAX_FREQ_HZ or bias_hz < 0:
        return None
    return Ramp(
        bias_hz=min(bias_hz, max_hz // BIAS_MAX_FRACTION),
        max_hz=max_hz,
        accel_time_ms=_ramp_time(memory.d[d + D_ACCEL]),
        decel_time_ms=_ramp_time(memory.d[d + D_DECEL]),
    )


def _ramp_time(word: int) -> int:
    return min(max(to_s16(word), RAMP_TIME_MIN_MS), RAMP_TIME_MAX_MS)
