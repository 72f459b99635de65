"""MR-J4-A parameters: the model's constants, DriveParams and the table that validates them.

Every value a drive may hold is checked here, on construction and by MRJ4A.set_parameter(), so
a bad value can never be stored (no AL.37). Rows cited as "HW" are in
docs/hardware.md#mr-j4-a; docs/drive.md lists the ranges
(tag R = assumed, configurable).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cellspec.errors import ParameterError
from cellspec.hardware import MRJ4_PA05_MAX, MRJ4_PA05_MIN

ENCODER_PULSES_PER_REV = 4_194_304  # 22-bit encoder (HW, R: the seed states it)
GEAR_RATIO_MIN = 1 / 27649  # MR-J4 allowed CMX/CDV range (R: widely quoted, not in HW)
GEAR_RATIO_MAX = 8484
GEAR_TERM_MAX = 16_777_215  # PA06/PA07 upper bound (R)
Z_PHASE_WIDTH_ENC = 1  # OP window width at each whole revolution (R, see docs/drive.md)
# PA21 (function selection A-3), HW PA05 row, R: digit 4 selects the electronic gear, 1 = PA05
# (initial), 0 = PA06/PA07; digit 1 = one-touch tuning (initial 1; no effect in this model).
PA21_GEAR_PA05 = 1
PA21_INITIAL = 0x1001
PA05_INITIAL = 10_000  # command pulses per revolution (HW PA05, R)
# SON -> RD (HW RD row, R): the base circuit turns on about 95 ms after SON and RD about 5 ms
# later; modelled as one step, servo on and RD together, at the end of the interval that
# reaches SON + RD_DELAY_NS. Command pulses before it are not followed (lost, counted).
RD_DELAY_NS = 100_000_000

AL_COMMAND_FREQUENCY = 0x35  # AL.35 (HW, R)
AL_ERROR_EXCESSIVE = 0x52  # AL.52 (HW, R)
AL_ENCODER = 0x20  # AL.20 encoder normal communication error 1 (R: injected fault only)
AL_PARAMETER = 0x37  # not raised: parameters are validated when set (docs/drive.md)
WARN_FORCED_STOP = 0xE6  # AL.E6 (HW, R)
WARN_STROKE_END = 0x99  # AL.99 (HW, R)


def _digits(value: int) -> tuple[int, int, int, int]:
    """The four hex digits of a PA word, 1st (lowest) first, as the manual numbers them."""
    return (value & 0xF, (value >> 4) & 0xF, (value >> 8) & 0xF, (value >> 12) & 0xF)


def _check_range(name: str, value: int, low: int, high: int) -> None:
    if not low <= value <= high:
        raise ParameterError(f"{name}={value}: allowed range {low}..{high}")


def _check_pa01(value: int) -> None:
    d = _digits(value)
    if not 0 <= value <= 0xFFFF or d[:3] != (0, 0, 0) or d[3] > 1:
        raise ParameterError(
            f"PA01={value:#06x}: only position control is modelled: digits 1-3 must be 0 "
            "(position mode), digit 4 0 or 1 (allowed 0000h, 1000h)"
        )


def _check_pa13(value: int) -> None:
    d = _digits(value)
    if not 0 <= value <= 0x0FFF or d[0] > 2 or d[1] > 1 or d[2] > 3:
        raise ParameterError(
            f"PA13={value:#06x}: digit 1 (form) 0-2, digit 2 (logic) 0-1, digit 3 (filter) "
            "0-3, digit 4 0 (allowed 0000h..0312h)"
        )


def _check_pa21(value: int) -> None:
    d = _digits(value)
    if not 0 <= value <= 0xFFFF or d[0] > 1 or d[1:3] != (0, 0) or d[3] > 1:
        raise ParameterError(
            f"PA21={value:#06x}: digit 1 (one-touch tuning) 0-1, digits 2-3 0, digit 4 "
            "(electronic gear selection: 0 PA06/PA07, 1 PA05) 0-1 (allowed 0000h..1001h)"
        )


def pa21_selects_pa05(pa21: int) -> bool:
    """PA21 digit 4, the electronic gear selection: 1 = PA05 pulses per revolution (the
    initial value), 0 = the gear PA06/PA07 (HW PA05, R)."""
    return (pa21 >> 12) & 0xF == PA21_GEAR_PA05


# name -> validator; the table set_parameter() and DriveParams() both use (HW rows, R ranges).
VALIDATORS: dict[str, Callable[[int], None]] = {
    "PA01": _check_pa01,
    "PA05": lambda v: _check_range("PA05", v, MRJ4_PA05_MIN, MRJ4_PA05_MAX),
    "PA06": lambda v: _check_range("PA06", v, 1, GEAR_TERM_MAX),
    "PA07": lambda v: _check_range("PA07", v, 1, GEAR_TERM_MAX),
    "PA10": lambda v: _check_range("PA10", v, 0, 65535),
    "PA13": _check_pa13,
    "PA14": lambda v: _check_range("PA14", v, 0, 1),
    "PA21": _check_pa21,
    "PC17": lambda v: _check_range("PC17", v, 0, 10000),
    "PC43": lambda v: _check_range("PC43", v, 1, 1000),
    "PC51": lambda v: _check_range("PC51", v, 0, 20000),
}

# Names this model once gave a parameter that the MR-J4-A calls otherwise: old -> (new, why).
RENAMED: dict[str, tuple[str, str]] = {
    "PC24": ("PC43", "the error excessive alarm level (AL.52) is PC43 on the MR-J4-A; PC24 is "
             "a function-selection word"),
}  # fmt: skip


@dataclass(frozen=True, slots=True)
class DriveParams:
    """The drive's parameters (PA/PC words) and the model constants a real unit fixes in
    hardware or tuning. Constructing one validates every field (ParameterError)."""

    pa01: int = 0x1000  # operation mode: position control (R: MR-J4-A initial value)
    pa05: int = PA05_INITIAL  # FBP command pulses per rev, used when PA21 selects it (HW, R)
    pa06: int = 1  # CMX electronic gear numerator, used when PA21 selects the gear (HW)
    pa07: int = 1  # CDV electronic gear denominator (HW)
    pa10: int = 100  # in-position range, command pulses (HW default 100)
    pa13: int = 0x0100  # command input form (HW initial 0100h: FP/RP, positive, <=1 Mpps)
    pa14: int = 0  # rotation direction: 0 forward = CCW, 1 forward = CW (R)
    pa21: int = PA21_INITIAL  # function selection A-3: digit 4 = the gear selection (HW, R)
    pc17: int = 50  # zero speed ZSP, r/min (R)
    pc43: int = 3  # error excessive alarm level, revolutions (HW PC43, default 3)
    pc51: int = 100  # forced stop deceleration time, ms from max speed to 0 (R)
    kp_rad_s: float = 37.0  # position loop gain (R: auto-tuning default response)
    max_speed_rpm: float = 6000.0  # motor maximum speed (R: HG-KR class)
    max_input_pps: int = 200_000  # open-collector command input limit (HW, R)

    def __post_init__(self) -> None:
        for name, check in VALIDATORS.items():
            check(getattr(self, name.lower()))
        check_gear(self.pa21, self.pa06, self.pa07)
        if not (self.kp_rad_s > 0 and self.max_speed_rpm > 0 and self.max_input_pps > 0):
            raise ParameterError(
                f"kp_rad_s={self.kp_rad_s}, max_speed_rpm={self.max_speed_rpm}, "
                f"max_input_pps={self.max_input_pps}: each must be > 0"
            )

    def gear(self) -> tuple[int, int]:
        """(CMX, CDV): encoder pulses = command pulses × CMX / CDV. PA21 selects PA05
        (CMX/CDV = 4,194,304 / PA05) or the gear PA06/PA07 (docs/hardware.md#mr-j4-a PA05)."""
        if pa21_selects_pa05(self.pa21):
            return ENCODER_PULSES_PER_REV, self.pa05
        return self.pa06, self.pa07


def check_gear(pa21: int, pa06: int, pa07: int) -> None:
    """ParameterError unless CMX/CDV lies in the allowed range (only when PA21 selects it)."""
    if not pa21_selects_pa05(pa21) and not GEAR_RATIO_MIN < pa06 / pa07 < GEAR_RATIO_MAX:
        raise ParameterError(
            f"PA06/PA07={pa06}/{pa07}: CMX/CDV must lie in 1/27649..8484 "
            "(when changing both, set the one that keeps the ratio in range first)"
        )
