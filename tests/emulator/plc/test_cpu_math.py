"""Arithmetic, logic, block, bit and float instructions, expectations from the FX3U
programming manual's descriptions (worked by hand, not read off the emulator)."""

from __future__ import annotations

import math
import struct

import pytest

from emulator.plc.cpu import FX3UCpu

MS = 1_000_000


def run(text: str, scans: int = 1, **words: int) -> FX3UCpu:
    """Load `LD M8000` + text, preset D words (D0=..., as signed 16-bit), scan."""
    cpu = FX3UCpu()
    cpu.load_program("LD M8000\n" + text, file="t.il")
    for name, value in words.items():
        cpu.memory.set_word("D", int(name[1:]), value)
    cpu.run()
    for k in range(scans):
        cpu.scan(k * MS, MS)
    return cpu


def f32(cpu: FX3UCpu, i: int) -> float:
    d = cpu.memory.d
    return float(struct.unpack("<f", struct.pack("<HH", d[i], d[i + 1]))[0])


def put_f32(cpu: FX3UCpu, i: int, value: float) -> None:
    lo, hi = struct.unpack("<HH", struct.pack("<f", value))
    cpu.memory.d[i], cpu.memory.d[i + 1] = lo, hi


def single(x: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


# ---- integer arithmetic -------------------------------------------------------------------
def test_mul_16_gives_a_32_bit_product_low_word_first() -> None:
    cpu = run("MUL D0 D1 D10\n", D0=300, D1=-7)
    assert cpu.memory.get_s32("D", 10) == -2100
    cpu = run("MUL D0 D1 D10\n", D0=32767, D1=32767)
    assert cpu.memory.get_s32("D", 10) == 1_073_676_289  # beyond 16 bits: no overflow
    assert (cpu.memory.d[10], cpu.memory.d[11]) == (0x0001, 0x3FFF)


def test_dmul_gives_64_bits_in_four_words() -> None:
    cpu = run("DMUL K100000 K-300000 D20\n")
    v = -30_000_000_000 & (1 << 64) - 1
    assert [cpu.memory.d[20 + k] for k in range(4)] == [(v >> (16 * k)) & 0xFFFF for k in range(4)]


def test_div_quotient_and_remainder_truncate_toward_zero() -> None:
    cpu = run("DIV D0 D1 D10\n", D0=-100, D1=7)
    assert (cpu.memory.get_s16("D", 10), cpu.memory.get_s16("D", 11)) == (-14, -2)
    cpu = run("DDIV K1000000 K-7 D20\n")
    assert cpu.memory.get_s32("D", 20) == -142857 and cpu.memory.get_s32("D", 22) == 1


def test_div_by_zero_is_an_operation_error_and_keeps_the_destination() -> None:
    cpu = run("DIV D0 D1 D10\nLD M8000\nMOV K5 D20\n", D0=10, D1=0, D10=77, D11=88)
    mem = cpu.memory
    assert (mem.d[10], mem.d[11]) == (77, 88)
    # M8067 + M8004, D8067 = 6706 (value out of range), D8069 = DIV's step: LD M8000 is step 0
    assert (mem.m[8067], mem.m[8004], mem.d[8067], mem.d[8069], mem.d[8004]) == (
        1, 1, 6706, 1, 8067,
    )  # fmt: skip
    assert mem.d[20] == 5  # the scan goes on


def test_add_flags_and_inc_dec_wrap() -> None:
    cpu = run("ADD D0 D1 D2\n", D0=32767, D1=1)
    assert cpu.memory.get_s16("D", 2) == -32768 and cpu.memory.m[8022] == 1
    cpu = run("SUB D0 D1 D2\n", D0=5, D1=5)
    assert cpu.memory.d[2] == 0 and cpu.memory.m[8020] == 1


def test_word_logic_and_neg() -> None:
    cpu = run(
        "WAND H0FF0 H3C3C D0\nWOR H0F00 H00F0 D1\nWXOR HFFFF H00FF D2\nNEG D3\n"
        "DAND H12345678 HFF00FF D4\n",
        D3=-32768,
    )
    d = cpu.memory.d
    assert (d[0], d[1], d[2]) == (0x0C30, 0x0FF0, 0xFF00)
    assert cpu.memory.get_s16("D", 3) == -32768  # -(-32768) does not fit: wraps
    assert cpu.memory.get_s32("D", 4) == 0x00340078
    cpu = run("NEG D0\n", D0=5)
    assert cpu.memory.get_s16("D", 0) == -5


def test_zcp_and_cmp_bands() -> None:
    for value, bits in ((-5, (1, 0, 0)), (0, (0, 1, 0)), (10, (0, 1, 0)), (11, (0, 0, 1))):
        cpu = run("ZCP K0 K10 D0 M10\n", D0=value)
        assert tuple(cpu.memory.m[10:13]) == bits, value


# ---- block moves and bits -----------------------------------------------------------------
def test_bmov_fmov_and_overlap() -> None:
    cpu = run("BMOV D0 D1 K3\n", D0=1, D1=2, D2=3, D3=4)
    assert list(cpu.memory.d[0:5]) == [1, 1, 2, 3, 0]  # moved as a block, not smeared
    cpu = run("FMOV K-1 D10 K4\nDFMOV K70000 D20 K2\n")
    assert list(cpu.memory.d[10:15]) == [0xFFFF] * 4 + [0]
    assert cpu.memory.get_s32("D", 20) == 70000 and cpu.memory.get_s32("D", 22) == 70000


def test_alt_toggles_every_execution_and_altp_once_per_edge() -> None:
    cpu = run("ALT M0\nLD X0\nALTP M1\n", scans=3)
    assert cpu.memory.m[0] == 1  # three executions
    cpu.memory.x[0] = 1
    for k in range(3, 6):
        cpu.scan(k * MS, MS)
    assert cpu.memory.m[1] == 1  # one rising edge


def test_sftl_and_sftr_shift_the_run_and_fill_from_the_source() -> None:
    cpu = FX3UCpu()
    cpu.load_program("LD X0\nSFTLP X1 M0 K8 K2\nLD X2\nSFTRP X3 M20 K4 K1\n", file="t.il")
    cpu.run()
    m, x = cpu.memory.m, cpu.memory.x
    m[0:8] = bytes([1, 0, 0, 0, 0, 0, 1, 1])
    m[20:24] = bytes([1, 1, 0, 1])
    x[1], x[2] = 1, 0  # X001 = 1, X002 = 0: the two fill bits are X001, X002
    x[0] = 1
    x[2] = 0
    x[3] = 1
    cpu.scan(0, MS)
    assert list(m[0:8]) == [1, 0, 1, 0, 0, 0, 0, 0]  # M6, M7 fall off the top
    x[2] = 1
    cpu.scan(MS, MS)
    assert list(m[20:24]) == [1, 0, 1, 1]  # M20 falls off; X003 fills M23


# ---- floats ----------------------------------------------------------------------------
def test_flt_int_round_trip_and_int_discards_the_fraction() -> None:
    cpu = run("FLT D0 D10\nDFLT K16777217 D12\nINT E-3.7 D14\nDINT E123456.9 D16\n", D0=-1234)
    assert f32(cpu, 10) == -1234.0
    assert f32(cpu, 12) == 16777216.0  # 2^24 + 1 is not a single: rounds to even
    assert cpu.memory.get_s16("D", 14) == -3
    assert cpu.memory.get_s32("D", 16) == 123456


def test_int_out_of_range_sets_carry_and_keeps_the_destination() -> None:
    cpu = run("INT E40000 D0\n", D0=9)
    assert cpu.memory.d[0] == 9 and cpu.memory.m[8022] == 1
    cpu = run("INT E0.25 D0\n", D0=9)
    assert cpu.memory.d[0] == 0 and (cpu.memory.m[8020], cpu.memory.m[8021]) == (1, 1)


def test_float_arithmetic_is_single_precision() -> None:
    cpu = run("DEADD E0.1 E0.2 D0\nDEMUL E1.1 E1.1 D2\nDEDIV K1 K3 D4\nDESUB E1 E1 D6\n")
    assert f32(cpu, 0) == single(single(0.1) + single(0.2))
    assert f32(cpu, 2) == single(single(1.1) * single(1.1))
    assert f32(cpu, 4) == single(1 / 3) and f32(cpu, 4) != 1 / 3
    assert f32(cpu, 6) == 0.0 and cpu.memory.m[8020] == 1  # zero flag


def test_float_overflow_sets_carry_and_stores_the_largest_single() -> None:
    cpu = run("DEMUL E3E38 E10 D0\n")
    assert f32(cpu, 0) == struct.unpack("<f", struct.pack("<I", 0x7F7FFFFF))[0]
    assert cpu.memory.m[8022] == 1 and cpu.memory.m[8067] == 0
    cpu = run("DEMUL E1E-30 E1E-30 D0\n")
    assert f32(cpu, 0) == 2.0**-126 and cpu.memory.m[8021] == 1  # borrow: below 2^-126


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("DSQR E-1 D0\n", "square root of a negative"),
        ("DASIN E1.5 D0\n", "asin outside -1..1"),
        ("DACOS E-2 D0\n", "acos outside -1..1"),
        ("DEDIV E1 E0 D0\n", "division by zero"),
    ],
)
def test_float_domain_errors_are_operation_errors(text: str, where: str) -> None:
    cpu = run(text, D0=123, D1=456)
    mem = cpu.memory
    assert (mem.d[0], mem.d[1]) == (123, 456), where
    assert (mem.m[8067], mem.d[8067], mem.d[8069]) == (1, 6706, 1), where


def test_a_pair_that_is_not_a_number_is_an_operation_error() -> None:
    cpu = FX3UCpu()
    cpu.load_program("LD M8000\nDEADD D0 E1 D2\n", file="t.il")
    cpu.memory.d[0], cpu.memory.d[1] = 0, 0x7FC0  # a NaN pattern
    cpu.run()
    cpu.scan(0, MS)
    assert cpu.memory.m[8067] == 1 and cpu.memory.d[8067] == 6706


def test_trig_conversions_and_compare() -> None:
    cpu = run(
        "DRAD E180 D0\nDSIN D0 D2\nDCOS E0 D4\nDTAN E0.5 D6\nDATAN E1 D8\nDDEG E1 D10\n"
        "DSQR E2 D12\nDEMOV E-2.5 D14\nDECMP E1 E2 M0\nDEZCP E0 E10 E-1 M3\n"
    )
    assert f32(cpu, 0) == single(single(180.0) * math.pi / 180)
    assert f32(cpu, 2) == single(math.sin(f32(cpu, 0)))
    assert f32(cpu, 4) == 1.0
    assert f32(cpu, 6) == single(math.tan(0.5))
    assert f32(cpu, 8) == single(math.pi / 4)
    assert f32(cpu, 10) == single(180 / math.pi)
    assert f32(cpu, 12) == single(math.sqrt(2))
    assert f32(cpu, 14) == -2.5
    assert list(cpu.memory.m[0:3]) == [0, 0, 1]  # 1 < 2
    assert list(cpu.memory.m[3:6]) == [1, 0, 0]  # -1 below the band 0..10


def test_demovp_runs_once_per_rising_edge() -> None:
    cpu = FX3UCpu()
    cpu.load_program("LD X0\nDEADDP D0 E1 D0\n", file="t.il")
    cpu.run()
    cpu.memory.x[0] = 1
    for k in range(4):
        cpu.scan(k * MS, MS)
    assert f32(cpu, 0) == 1.0
