"""FX2N-1PG buffer memory as data: BFM numbers, bits, power-on defaults and error codes.

R throughout (docs/hardware.md#fx2n-1pg: no manual page was found; the paper confirms BFM#3 b8).
`emulator.pulse_unit.fx2n_1pg` runs the unit; this file only says where things are in its 32 BFMs,
so the table can be read (and documented, docs/positioning.md) on its own.
"""

from __future__ import annotations

from cellspec.devices import s32_from_words, s32_to_words
from cellspec.errors import DeviceError
from cellspec.hardware import FX2N_1PG_ADDRESS_LIMIT_PLS, FX2N_1PG_FREQ_MAX_HZ, FX2N_1PG_FREQ_MIN_HZ
from emulator.profile import Ramp

MODEL_CODE = 5110  # BFM #30
BFM_COUNT = 32
MAX_SPEED_HZ = FX2N_1PG_FREQ_MAX_HZ
MIN_SPEED_HZ = FX2N_1PG_FREQ_MIN_HZ
MAX_ADDRESS_PLS = FX2N_1PG_ADDRESS_LIMIT_PLS  # target/zero-point address range

# BFM numbers (docs/hardware.md#fx2n-1pg); 32-bit items name their low word.
BFM_PULSE_RATE = 0
BFM_FEED_RATE = 1
BFM_PARAMETERS = 3
BFM_MAX_SPEED = 4
BFM_BIAS_SPEED = 6
BFM_JOG_SPEED = 7
BFM_ZERO_RETURN_SPEED = 9
BFM_CREEP_SPEED = 11
BFM_ZERO_SIGNAL_COUNT = 12
BFM_ZERO_POINT_ADDRESS = 13
BFM_ACCEL_TIME = 15
BFM_TARGET_I = 17
BFM_SPEED_I = 19
BFM_TARGET_II = 21
BFM_SPEED_II = 23
BFM_COMMAND = 25
BFM_CURRENT_ADDRESS = 26
BFM_STATUS = 28
BFM_ERROR_CODE = 29
BFM_MODEL_CODE = 30
READ_ONLY = frozenset({BFM_STATUS, BFM_ERROR_CODE, BFM_MODEL_CODE})  # TO is ignored (R)

# Power-on defaults (R): (BFM, value, 32-bit?)
DEFAULTS: tuple[tuple[int, int, bool], ...] = (
    (BFM_PULSE_RATE, 2000, False),
    (BFM_FEED_RATE, 1000, True),
    (BFM_PARAMETERS, 0x0000, False),
    (BFM_MAX_SPEED, 100_000, True),
    (BFM_BIAS_SPEED, 0, False),
    (BFM_JOG_SPEED, 10_000, True),
    (BFM_ZERO_RETURN_SPEED, 50_000, True),
    (BFM_CREEP_SPEED, 1_000, False),
    (BFM_ZERO_SIGNAL_COUNT, 10, False),
    (BFM_ZERO_POINT_ADDRESS, 0, True),
    (BFM_ACCEL_TIME, 100, False),
    (BFM_TARGET_I, 0, True),
    (BFM_SPEED_I, 10, True),
    (BFM_TARGET_II, 0, True),
    (BFM_SPEED_II, 10, True),
    (BFM_COMMAND, 0, False),
    (BFM_CURRENT_ADDRESS, 0, True),
    (BFM_STATUS, 0x0001, False),  # READY
    (BFM_ERROR_CODE, 0, False),
    (BFM_MODEL_CODE, MODEL_CODE, False),
)

# #3 parameter bits
P_UNIT_MASK = 0x0003
P_MULTIPLIER_MASK = 0x0030
P_PLS_DIR = 1 << 8  # 0 = FP/RP, 1 = PLS/DIR (the paper sets 1)
P_ROTATION = 1 << 9  # 1: forward pulses decrease the current address
P_ZERO_RETURN_FORWARD = 1 << 10  # R: 0 = return toward decreasing address
P_DOG_REVERSE = 1 << 12
P_COUNT_AFTER_DOG = 1 << 13  # 0: count zero signals from the DOG's front end; 1: after it
P_STOP_REVERSE = 1 << 14

# #25 command bits
C_ERROR_RESET = 1 << 0
C_STOP = 1 << 1
C_FORWARD_LIMIT = 1 << 2
C_REVERSE_LIMIT = 1 << 3
C_JOG_FORWARD = 1 << 4
C_JOG_REVERSE = 1 << 5
C_ZERO_RETURN = 1 << 6
C_RELATIVE = 1 << 8
C_START = 1 << 9
C_UNSUPPORTED = 0x3C00  # b10-b13: interrupt, two-speed, external command, variable speed

# #28 status bits
S_READY = 1 << 0
S_FORWARD = 1 << 1  # R: 1 = last motion toward increasing address
S_ZERO_DONE = 1 << 2
S_OVERFLOW = 1 << 3
S_ERROR = 1 << 4
S_POSITIONING_DONE = 1 << 5

# #29 error codes (R): 10 x (BFM number of the offending item) + kind.
ERR_RANGE = 1  # value out of its range
ERR_UNSUPPORTED = 2  # a setting or command this model does not run


def error_code(bfm: int, kind: int) -> int:
    """#29 code for a bad item: 10 x its BFM number (low word for a pair) + kind (R)."""
    return 10 * bfm + kind


def default_bfm() -> list[int]:
    """The 32 BFM words at power-on (DEFAULTS, 32-bit items low word first)."""
    words = [0] * BFM_COUNT
    for index, value, wide in DEFAULTS:
        low, high = s32_to_words(value)
        words[index] = low
        if wide:
            words[index + 1] = high
    return words


def check_index(index: int) -> None:
    """Raise `DeviceError` unless BFM #index exists (#0-#31)."""
    if not 0 <= index < BFM_COUNT:
        raise DeviceError(f"FX2N-1PG has BFM #0-#{BFM_COUNT - 1}; #{index} does not exist")


def bfm_ramp(bfm: list[int]) -> Ramp | int:
    """The ramp #3, #4-#6 and #15 give, or the #29 error code of the first bad item (R)."""
    if bfm[BFM_PARAMETERS] & (P_UNIT_MASK | P_MULTIPLIER_MASK):
        return error_code(BFM_PARAMETERS, ERR_UNSUPPORTED)
    max_hz = s32_from_words(bfm[BFM_MAX_SPEED], bfm[BFM_MAX_SPEED + 1])
    if not MIN_SPEED_HZ <= max_hz <= MAX_SPEED_HZ:
        return error_code(BFM_MAX_SPEED, ERR_RANGE)
    bias_hz = bfm[BFM_BIAS_SPEED]
    if bias_hz > max_hz:
        return error_code(BFM_BIAS_SPEED, ERR_RANGE)
    time_ms = bfm[BFM_ACCEL_TIME]
    if time_ms > 0x7FFF:
        return error_code(BFM_ACCEL_TIME, ERR_RANGE)
    # #15 is one time for both ramps: slope (max - bias) / time (docs/hardware.md#fx3u-positioning).
    return Ramp(bias_hz, max_hz, time_ms, time_ms)
