"""Digit-designated bit devices (KnX, KnY, KnM, KnS), values worked out by hand.

FX3U programming manual, digit designation: Kn covers 4n consecutive bits from the head, the
head is bit 0; a 16-bit read of K1-K3 and a 32-bit read of K1-K7 give 0 in the upper bits;
a write stores only the 4n low bits and leaves every other device alone.
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.plc.cpu import FX3UCpu
from emulator.plc.il import parse_program
from tests.helpers.bfm import BfmUnit

MS = 1_000_000


def oct_y(name: str) -> int:
    """Y/X index of an octal device number written as in the manual ("Y021" -> 17)."""
    return int(name[1:], 8)


def run_once(text: str, cpu: FX3UCpu | None = None, *, drive: bool = True) -> FX3UCpu:
    """Load `text` (with `drive`, after LD M8000: always ON in RUN) and scan once."""
    cpu = cpu if cpu is not None else FX3UCpu()
    cpu.load_program(("LD M8000\n" if drive else "") + text, file="t.il")
    cpu.run()
    cpu.scan(0, MS)
    return cpu


def prepared(**bits: int) -> FX3UCpu:
    """A CPU with the named M/X/Y/S bits set (keys like M400, X037, Y013)."""
    cpu = FX3UCpu()
    for name, value in bits.items():
        kind = name[0]
        index = int(name[1:], 8) if kind in "XY" else int(name[1:])
        cpu.memory.bit_table(kind)[index] = value
    return cpu


def test_k4m400_packs_head_as_bit0() -> None:
    # M400 -> bit 0 (1), M402 -> bit 2 (4), M405 -> bit 5 (32): 0x0025
    cpu = run_once("MOV K4M400 D0\n", prepared(M400=1, M402=1, M405=1, M399=1, M416=1))
    assert cpu.memory.d[0] == 0x0025


def test_mov_h1234_k4y010_sets_exactly_these_outputs() -> None:
    # 0x1234 = bits 2, 4, 5, 9, 12. From Y010 (octal): bit 2 Y012, 4 Y014, 5 Y015, bit 9 =
    # Y010 + 9 = Y021, bit 12 = Y024. Everything else in Y010-Y027 OFF, Y007 / Y030 untouched.
    cpu = run_once("MOV H1234 K4Y010\n", prepared(Y007=1, Y013=1, Y030=1))
    on = {oct_y(n) for n in ("Y012", "Y014", "Y015", "Y021", "Y024")}
    for i in range(oct_y("Y010"), oct_y("Y027") + 1):
        assert cpu.memory.y[i] == (1 if i in on else 0), f"Y{i:03o}"
    assert cpu.memory.y[oct_y("Y007")] == 1
    assert cpu.memory.y[oct_y("Y030")] == 1


def test_mov_h1234_k2y010_stores_only_the_low_8_bits() -> None:
    # K2Y010 = Y010-Y017; 0x1234 & 0xFF = 0x34 = bits 2, 4, 5 -> Y012, Y014, Y015.
    # Y020-Y027 are outside the operand: Y020 stays ON, Y021/Y024 stay OFF.
    cpu = run_once("MOV H1234 K2Y010\n", prepared(Y013=1, Y020=1))
    y = cpu.memory.y
    assert [i for i in range(oct_y("Y010"), oct_y("Y030")) if y[i]] == [
        oct_y("Y012"),
        oct_y("Y014"),
        oct_y("Y015"),
        oct_y("Y020"),
    ]


def test_x_heads_are_octal_k2x020_and_k4x020() -> None:
    # K2X020 = X020-X027 (8 bits), K4X020 = X020-X037 (16 bits, X037 = bit 15 = sign).
    cpu = prepared(X020=1, X027=1, X030=1, X037=1, X040=1)
    run_once("MOV K2X020 D0\nMOV K4X020 D1\nCMP K4X020 K0 M10\nDCMP K4X020 K0 M20\n", cpu)
    mem = cpu.memory
    assert mem.d[0] == 1 + 128  # X020, X027
    assert mem.d[1] == 1 + 128 + 256 + 32768  # + X030 (bit 8), X037 (bit 15)
    assert (mem.m[10], mem.m[11], mem.m[12]) == (0, 0, 1)  # 16-bit: negative, < 0
    assert (mem.m[20], mem.m[21], mem.m[22]) == (1, 0, 0)  # 32-bit: 33153 zero-extended, > 0


def test_k1_to_k3_read_zero_extended_and_k4_signed() -> None:
    cpu = prepared(**{f"M{i}": 1 for i in range(16)})  # M0-M15 all ON
    text = "LD> K3M0 K0\nOUT Y000\nLD= K3M0 K4095\nOUT Y001\nLD= K4M0 K-1\nOUT Y002\n"
    run_once(text, cpu, drive=False)
    assert cpu.memory.y[0:3] == bytearray(b"\x01\x01\x01")


def test_32bit_reads_k7_zero_extended_and_k8_signed() -> None:
    cpu = prepared(**{f"M{i}": 1 for i in range(32)})  # M0-M31 all ON
    run_once("DMOV K7M0 D0\nLDD= K8M0 K-1\nOUT Y000\nLDD= K7M0 K268435455\nOUT Y001\n", cpu)
    assert cpu.memory.get_s32("D", 0) == (1 << 28) - 1
    assert cpu.memory.y[0:2] == bytearray(b"\x01\x01")


def test_dmov_k4m0_zero_extends_bit15() -> None:
    cpu = run_once("DMOV K4M0 D0\n", prepared(M15=1, M16=1))
    assert (cpu.memory.d[0], cpu.memory.d[1]) == (0x8000, 0)


def test_k8m10_round_trip_negative() -> None:
    # -123456 = 0xFFFE1DC0 (123456 = 0x1E240; invert 0xFFFE1DBF, +1). Bits from M10:
    # 0xC0 -> bits 6, 7; 0xD (bits 8-11) -> 8, 10, 11; 0x1 (12-15) -> 12; 0xE (16-19) -> 17,
    # 18, 19; 0xFFF -> bits 20-31.
    bits = {6, 7, 8, 10, 11, 12, 17, 18, 19, *range(20, 32)}
    cpu = run_once("DMOV K-123456 K8M10\nDMOV K8M10 D20\n", prepared(M9=1, M42=0, M10=1))
    mem = cpu.memory
    for b in range(32):
        assert mem.m[10 + b] == (1 if b in bits else 0), f"M{10 + b}"
    assert mem.m[9] == 1 and mem.m[42] == 0  # outside the operand: untouched
    assert (mem.d[20], mem.d[21]) == (0x1DC0, 0xFFFE)
    assert mem.get_s32("D", 20) == -123456


def test_write_leaves_the_bits_beyond_4n_alone() -> None:
    cpu = run_once("MOV K-1 K1M0\n", prepared(M4=0, M5=1))
    assert cpu.memory.m[0:6] == bytearray(b"\x01\x01\x01\x01\x00\x01")


def test_inc_dec_wrap_within_the_digits() -> None:
    # K1M0 = 15 -> INC -> 16, only the low 4 bits stored: 0; M4 stays ON.
    cpu = run_once("INC K1M0\nDEC K1M10\n", prepared(M0=1, M1=1, M2=1, M3=1, M4=1, M14=0))
    mem = cpu.memory
    assert mem.m[0:5] == bytearray(b"\x00\x00\x00\x00\x01")
    assert mem.m[10:15] == bytearray(b"\x01\x01\x01\x01\x00")  # 0 - 1 = -1 -> 1111


def test_add_sub_with_digit_operands() -> None:
    cpu = prepared(**{f"M{i}": 1 for i in range(15)})  # K4M0 = 0x7FFF = 32767
    cpu.memory.d[10], cpu.memory.d[11] = 100, 200
    run_once("ADD D10 D11 K2M100\nDSUB K0 K1 K8M200\nADD K4M0 K1 D0\n", cpu)
    mem = cpu.memory
    assert mem.d[0] == 0x8000  # 32767 + 1 wraps to -32768
    assert mem.m[8022] == 1  # carry (M8022, last ADD): the 16-bit result passed 32767
    # 300 = 0x12C; K2M100 keeps 0x2C = bits 2, 3, 5 -> M102, M103, M105
    assert [i for i in range(100, 110) if mem.m[i]] == [102, 103, 105]
    assert all(mem.m[200:232]) and mem.m[232] == 0  # -1: 32 ones, M232 untouched


def test_comparison_contacts() -> None:
    cpu = prepared(M0=1, M2=1)  # K4M0 = 5
    text = "LD= K4M0 K5\nOUT Y000\nLD<> K1M0 K5\nOUT Y001\nLD= K4M0 K0\nOR< K4M0 K6\nOUT Y002\n"
    run_once(text, cpu, drive=False)
    assert cpu.memory.y[0:3] == bytearray(b"\x01\x00\x01")


def test_from_into_k4m400_and_to_from_digits() -> None:
    # BFM#28 = 0xA00B = bits 0, 1, 3, 13, 15 -> M400, M401, M403, M413, M415
    unit = BfmUnit({28: 0xA00B, 26: 0x0001, 27: 0x8000})
    cpu = FX3UCpu(units={0: unit})
    cpu.memory.m[399] = cpu.memory.m[416] = 1
    cpu.memory.m[404] = 1  # inside the operand: overwritten with 0
    cpu.memory.m[100] = cpu.memory.m[103] = 1  # K1M100 = 9
    cpu.memory.m[200] = cpu.memory.m[215] = 1  # K4M200 = 0x8001
    run_once(
        "FROM K0 K28 K4M400 K1\nDFROM K0 K26 K8M0 K1\nTO K0 K5 K1M100 K1\nDTO K0 K6 K4M200 K1\n",
        cpu,
    )
    mem = cpu.memory
    assert [i for i in range(399, 417) if mem.m[i]] == [399, 400, 401, 403, 413, 415, 416]
    assert [i for i in range(33) if mem.m[i]] == [0, 31]  # 0x80000001
    assert unit.bfm[5] == 9
    assert (unit.bfm[6], unit.bfm[7]) == (0x8001, 0)  # DTO of K4: zero-extended high word
    assert mem.m[8067] == 0


def test_from_count_2_fills_consecutive_groups() -> None:
    unit = BfmUnit({10: 0x0003, 11: 0x0001})
    cpu = run_once("FROM K0 K10 K1M0 K2\n", FX3UCpu(units={0: unit}))
    # K1M0 x 2: BFM#10 -> M0-M3 (0x3 -> M0, M1), BFM#11 -> M4-M7 (0x1 -> M4)
    assert cpu.memory.m[0:9] == bytearray(b"\x01\x01\x00\x00\x01\x00\x00\x00\x00")


def test_from_refused_by_the_unit_leaves_the_bits_alone() -> None:
    unit = BfmUnit({31: 0xFFFF})
    cpu = FX3UCpu(units={0: unit})
    cpu.memory.m[405] = 1
    run_once("FROM K0 K31 K4M400 K2\n", cpu)  # BFM#32 raises
    mem = cpu.memory
    assert mem.m[400:432] == bytearray(5) + b"\x01" + bytearray(26)
    assert (mem.m[8067], mem.d[8067], mem.d[8069]) == (1, 6708, 1)  # refused: step 1


def test_palletizer_forms_parse_and_run() -> None:
    unit = BfmUnit({28: 0x0025, 26: 0x4321, 27: 0xFFFF})
    cpu = prepared(M30=1, M45=1, M60=1, M10=1, M41=1)
    cpu.units[0] = unit
    run_once(
        "FROM K0 K28 K4M400 K1\nMOV K4M30 D30\nMOV K4M60 D60\nDMOV K8M10 D20\n"
        "DFROM K0 K26 D116 K1\n",
        cpu,
    )
    mem = cpu.memory
    assert [i for i in range(400, 416) if mem.m[i]] == [400, 402, 405]
    assert mem.d[30] == 0x8801  # K4M30 = M30-M45: M30 bit 0, M41 bit 11, M45 bit 15
    assert mem.d[60] == 1
    # K8M10 = M10-M41: M10 bit 0, M30 bit 20, M41 bit 31 -> 0x80100001
    assert (mem.d[20], mem.d[21]) == (0x0001, 0x8010)
    assert mem.get_s32("D", 116) == -0xBCDF  # 0xFFFF4321


@settings(max_examples=60, deadline=None)
@given(
    value=st.integers(-(1 << 31), (1 << 31) - 1),
    digits=st.integers(1, 8),
    head=st.integers(0, 7600),
)
def test_32bit_round_trip_matches_the_bit_formula(value: int, digits: int, head: int) -> None:
    nbits = 4 * digits
    cpu = FX3UCpu()
    cpu.memory.m[head + nbits] = 1  # the next bit: outside the operand, must stay ON
    run_once(f"DMOV K{value} K{digits}M{head}\nDMOV K{digits}M{head} D0\n", cpu)
    mem = cpu.memory
    for b in range(nbits):
        assert mem.m[head + b] == (value >> b) & 1
    assert mem.m[head + nbits] == 1
    low = value & ((1 << nbits) - 1)
    expected = low - (1 << 32) if digits == 8 and low >= 1 << 31 else low
    assert mem.get_s32("D", 0) == expected


def test_all_palletizer_forms_are_accepted_by_the_parser() -> None:
    prog = parse_program(
        "LD M8000\nFROM K0 K28 K4M400 K1\nMOV K4M30 D30\nDMOV K8M10 D20\nDFROM K0 K26 D116 K1\n"
    )
    kinds = [(o.kind, o.value, o.digits) for i in prog.instructions[1:] for o in i.operands]
    assert ("KM", 400, 4) in kinds and ("KM", 30, 4) in kinds and ("KM", 10, 8) in kinds
