"""Index registers V0-V7 / Z0-Z7 (FX3U: Z0 = D8028, V0 = D8029, Z1-Z7 / V1-V7 = D8182-D8195)
and indexed operands D100Z0: the device number plus the register's signed value."""

from __future__ import annotations

import pytest

from cellspec.errors import ProgramError
from emulator.plc.cpu import FX3UCpu
from emulator.plc.il import parse_program

MS = 1_000_000


def run(text: str) -> FX3UCpu:
    cpu = FX3UCpu()
    cpu.load_program("LD M8000\n" + text, file="t.il")
    cpu.run()
    cpu.scan(0, MS)
    return cpu


def test_z_and_v_are_word_devices_and_zn_vn_a_32_bit_pair() -> None:
    cpu = run("MOV K5 Z0\nMOV K-3 V0\nDMOV K100000 Z1\nMOV K9 V7\n")
    d = cpu.memory.d
    assert (d[8028], d[8029]) == (5, 0xFFFD)
    assert (d[8182], d[8183]) == (100000 & 0xFFFF, 100000 >> 16)  # Z1 low, V1 high
    assert d[8195] == 9


def test_an_indexed_operand_adds_the_signed_register() -> None:
    cpu = FX3UCpu()
    cpu.load_program(
        "LD M8000\nMOV K5 Z0\nMOV K7 D100Z0\nMOV K-3 V2\nMOV D10V2 D20\n"
        "FOR K4\nLD M8000\nADD D200Z1 K1 D200Z1\nINC Z1\nNEXT\n",
        file="t.il",
    )
    cpu.memory.d[7] = 42
    cpu.run()
    cpu.scan(0, MS)
    d = cpu.memory.d
    assert d[105] == 7  # D(100 + 5)
    assert d[20] == 42  # D(10 - 3)
    assert list(d[200:205]) == [1, 1, 1, 1, 0]  # a loop over D200-D203 by Z1


def test_an_index_outside_the_device_block_is_an_operation_error() -> None:
    cpu = run("MOV K-200 Z0\nMOV K1 D100Z0\nDMOV K1 D7998Z0\n")
    mem = cpu.memory
    assert (mem.m[8067], mem.d[8067]) == (1, 6706)
    cpu = run("MOV K1 Z0\nDMOV K1 D7998Z0\n")  # D7999 + D8000 would leave D0-D7999
    assert (cpu.memory.m[8067], cpu.memory.d[8067]) == (1, 6706)
    assert cpu.memory.d[7999] == 0


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("LD M8000\nDMOV K1 V0\n", "32-bit operations name Z0"),
        ("LD M8000\nDEADD D0Z0 E1 D2\n", "indexed device is not allowed here"),
        ("LD= D0Z0 K1\nOUT Y0\n", "indexed device is not allowed here"),
        ("LD M8000\nMOV K1 Z8\n", "index registers are V0-V7 and Z0-Z7"),
    ],
)
def test_indexing_where_it_is_not_modelled_is_refused(text: str, words: str) -> None:
    with pytest.raises(ProgramError) as info:
        parse_program(text, file="t.il")
    assert words in info.value.reason and info.value.line in (1, 2)
