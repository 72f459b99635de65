"""Parser refusals: each names file, line, column (1-based) and the reason."""

from __future__ import annotations

import pytest

from cellspec.errors import ProgramError
from emulator.plc.il import parse_program


def refuse(text: str) -> ProgramError:
    with pytest.raises(ProgramError) as info:
        parse_program(text, file="t.il")
    return info.value


def test_unknown_mnemonic_points_at_the_mnemonic() -> None:
    err = refuse("LD X000\n  FOO Y000\n")
    assert (err.file, err.line, err.column) == ("t.il", 2, 3)
    assert "FOO" in err.reason
    assert str(err).startswith("t.il:2:3:")


def test_octal_digit_8_on_x_is_refused_at_the_operand() -> None:
    err = refuse("LD X008\nOUT Y000\n")
    assert (err.line, err.column) == (1, 4)
    assert "octal" in err.reason


def test_octal_9_on_y() -> None:
    err = refuse("LD X000\nOUT Y019\n")
    assert (err.line, err.column) == (2, 5)


def test_nonexistent_device() -> None:
    err = refuse("LD M7700\nOUT Y000\n")  # M7680-M7999 do not exist
    assert (err.line, err.column) == (1, 4)


def test_wrong_operand_count_too_many_points_at_the_extra_operand() -> None:
    err = refuse("LD X000\nMOV K1 D0 D1\n")
    assert (err.line, err.column) == (2, 11)
    assert "2 operands" in err.reason


def test_wrong_operand_count_too_few_points_just_past_the_line() -> None:
    err = refuse("LD X000\nMOV K1\n")
    assert (err.line, err.column) == (2, 7)


def test_out_x_is_refused() -> None:
    err = refuse("LD X000\nOUT X001\n")
    assert (err.line, err.column) == (2, 5)
    assert "X" in err.reason


def test_mov_destination_constant_is_refused() -> None:
    err = refuse("LD X000\nMOV D0 K5\n")
    assert (err.line, err.column) == (2, 8)
    assert "constant" in err.reason


def test_32bit_operand_must_fit_two_devices() -> None:
    err = refuse("LD X000\nDMOV K1 D8511\n")
    assert (err.line, err.column) == (2, 9)
    assert "32-bit" in err.reason


def test_constant_range_depends_on_width() -> None:
    assert refuse("LD X0\nMOV K40000 D0\n").column == 5
    parse_program("LD X0\nDMOV K40000 D0\n")  # fits 32 bits


def test_positioning_output_must_be_y0_to_y2() -> None:
    err = refuse("LD X000\nDDRVA D100 D200 Y003 M100\n")
    assert (err.line, err.column) == (2, 17)


def test_timer_needs_a_preset_and_counter_16bit_refuses_32bit_op() -> None:
    assert refuse("LD X0\nOUT T0\n").line == 2
    assert refuse("LD X0\nDMOV K1 C5\n").column == 9


def test_mps_depth_11_allowed_12_refused() -> None:
    ok = "LD X0\n" + "MPS\n" * 11 + "OUT Y0\n" + "MPP\nOUT Y1\n" * 11
    parse_program(ok)
    err = refuse("LD X0\n" + "MPS\n" * 12 + "OUT Y0\n" + "MPP\nOUT Y1\n" * 12)
    assert err.line == 13
    assert "deeper than 11" in err.reason


def test_mpp_underflow() -> None:
    err = refuse("LD X0\nOUT Y0\nMPP\nOUT Y1\n")
    assert err.line == 3
    assert "underflow" in err.reason


def test_unjoined_block_and_missing_output() -> None:
    assert "ANB/ORB" in refuse("LD X0\nLD X1\nOUT Y0\n").reason
    assert "no output" in refuse("LD X0\nAND X1\nEND\n").reason
    assert refuse("AND X0\nOUT Y0\n").line == 1
    assert refuse("LD X0\nOUT Y0\nOR X1\nOUT Y1\n").line == 3


def test_end_optional_but_nothing_after_it() -> None:
    assert parse_program("LD X0\nOUT Y0\n").instructions[-1].mnemonic == "OUT"
    err = refuse("LD X0\nOUT Y0\nEND\nLD X1\nOUT Y1\n")
    assert err.line == 4


def test_comments_blank_lines_case_and_columns_of_good_program() -> None:
    prog = parse_program("; header\n\n  ld x000 ; start\n\tout y000\nend\n", file="p.il")
    first = prog.instructions[0]
    assert (first.mnemonic, first.line, first.column) == ("LD", 3, 3)
    assert first.operands[0].kind == "X" and first.operands[0].value == 0
    assert prog.instructions[1].column == 2


def test_mnemonic_forms() -> None:
    prog = parse_program(
        "LD X0\nDMOVP K1 D0\nZRSTP M0 M10\nTOP K0 K1 D0 K1\nDSZR X0 X1 Y0 M200\n"
        "LDD>= D0 K5\nANDD<> D2 K1\nORD< D4 D6\nOUT Y1\n"
    )
    names = [(i.base, i.wide, i.pulse) for i in prog.instructions]
    assert names[1] == ("MOV", True, True)
    assert names[2] == ("ZRST", False, True)
    assert names[3] == ("TO", False, True)
    assert names[4] == ("DSZR", False, False)
    assert names[5] == ("LD>=", True, False)


def test_zrst_kinds_must_match_and_be_ordered() -> None:
    assert refuse("LD X0\nZRST M0 D10\n").column == 9
    assert refuse("LD X0\nZRST D10 D0\n").column == 10


def test_mode_p_not_allowed_on_positioning_or_d_on_zrst() -> None:
    assert refuse("LD X0\nDDRVAP D0 D2 Y0 M0\n").column == 1
    assert refuse("LD X0\nDZRST D0 D2\n").column == 1


# ---- digit-designated bit devices (KnX, KnY, KnM, KnS) ----
def test_digit_count_outside_1_to_8() -> None:
    err = refuse("LD X0\nDMOV K0M0 D0\n")
    assert (err.line, err.column) == (2, 6)
    assert "K1-K8" in err.reason
    assert "K1-K8" in refuse("LD X0\nDMOV K9M0 D0\n").reason


def test_more_than_4_digits_in_a_16bit_instruction() -> None:
    err = refuse("LD X0\nMOV K8M0 D0\n")
    assert (err.line, err.column) == (2, 5)
    assert "16-bit" in err.reason and "K1-K4" in err.reason
    assert refuse("LD X0\nADD D0 K1 K5M0\n").column == 11
    assert refuse("LD= K5M0 K1\nOUT Y0\n").column == 5
    parse_program("LD X0\nDMOV K8M0 D0\nDMOV K4M0 D2\nLDD= K8M0 K5\nOUT Y0\n")


def test_digit_run_past_the_device_range() -> None:
    err = refuse("LD X0\nMOV K4M7670 D0\n")  # M7670-M7685: M7680-M7999 do not exist
    assert (err.line, err.column) == (2, 5)
    assert "M7680-M7999" in err.reason
    err = refuse("LD X0\nDMOV K8M8500 D0\n")  # M8500-M8531, past M8511
    assert (err.line, err.column) == (2, 6)
    assert "M8500-M8531" in err.reason
    assert refuse("LD X0\nMOV K4Y370 D0\n").column == 5  # Y370-Y407 > Y377
    assert refuse("LD X0\nMOV D0 K4S4090\n").column == 8
    parse_program("LD X0\nMOV K4M7664 D0\nMOV K2Y370 D0\nDMOV K8M8480 D0\nMOV D0 K1S4092\n")


def test_digit_head_is_octal_for_x_and_y() -> None:
    err = refuse("LD X0\nMOV K2X018 D0\n")
    assert (err.line, err.column) == (2, 5)
    assert "octal" in err.reason


def test_x_cannot_be_a_digit_destination() -> None:
    err = refuse("LD X0\nMOV D0 K4X000\n")
    assert (err.line, err.column) == (2, 8)
    assert "destination" in err.reason
    assert refuse("LD X0\nINC K1X0\n").column == 5
    assert refuse("LD X0\nFROM K0 K28 K4X0 K1\n").column == 13
    parse_program("LD X0\nMOV K4X000 D0\nTO K0 K1 K4X0 K1\n")  # as a source: fine


def test_digits_refused_where_the_instruction_takes_none() -> None:
    assert "not allowed here" in refuse("LD X0\nZRST K4M0 K4M16\n").reason
    assert refuse("LD K4M0\nOUT Y0\n").column == 4  # a contact takes one bit
    assert refuse("LD X0\nOUT T0 K4M0\n").column == 8  # a timer preset
    assert refuse("LD X0\nCMP D0 K1 K4M0\n").column == 11  # CMP's destination is 3 bits
    assert refuse("LD X0\nDDRVA K8M0 D200 Y000 M100\n").column == 7  # choice: docs/il.md


def test_from_to_digit_run_with_count() -> None:
    # K4M7660 x 2 = M7660-M7691 crosses into the missing M7680-M7999: the count is blamed
    err = refuse("LD X0\nFROM K0 K28 K4M7660 K2\n")
    assert (err.line, err.column) == (2, 21)
    assert "32 bits" in err.reason
    parse_program("LD X0\nFROM K0 K28 K4M7648 K2\nDTO K0 K26 K8M0 K3\n")


@pytest.mark.parametrize("zero", ["X010", "X027", "M0"])
def test_dszr_zero_signal_outside_the_interrupt_inputs_is_refused(zero: str) -> None:
    # docs/hardware.md#positioning-instructions: the zero-phase signal is X000-X007 only (R)
    err = refuse(f"LD M0\nDSZR X000 {zero} Y000 M200\n")
    assert (err.file, err.line, err.column) == ("t.il", 2, 11)
    assert "X000-X007" in err.reason and zero in err.reason


def test_dszr_zero_signal_on_x007_loads() -> None:
    program = parse_program("LD M0\nDSZR X000 X007 Y000 M200\nEND\n", file="t.il")
    assert program is not None
