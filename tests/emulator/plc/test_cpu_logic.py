"""Contact logic and applied instructions, with expectations worked out by hand."""

from __future__ import annotations

import itertools
import operator
from collections.abc import Callable

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.plc.cpu import FX3UCpu

MS = 1_000_000


class Rig:
    """A CPU in RUN, scanned at 1 ms steps of virtual time."""

    def __init__(self, text: str) -> None:
        self.cpu = FX3UCpu()
        self.cpu.load_program(text, file="t.il")
        self.cpu.run()
        self.now_ns = 0
        self.mem = self.cpu.memory

    def scan(self, n: int = 1) -> None:
        for _ in range(n):
            self.cpu.scan(self.now_ns, MS)
            self.now_ns += MS


def test_self_holding_rung() -> None:
    rig = Rig("LD X000\nOR Y000\nANI X001\nOUT Y000\nEND\n")
    rig.scan()
    assert rig.mem.y[0] == 0
    rig.mem.x[0] = 1
    rig.scan()
    rig.mem.x[0] = 0
    rig.scan(3)
    assert rig.mem.y[0] == 1  # held through its own contact
    rig.mem.x[1] = 1
    rig.scan()
    assert rig.mem.y[0] == 0


def test_anb_orb_truth_tables() -> None:
    rig = Rig(
        "LD X0\nOR X1\nLD X2\nOR X3\nANB\nOUT Y0\n"  # (X0 + X1)(X2 + X3)
        "LD X0\nAND X1\nLD X2\nAND X3\nORB\nOUT Y1\n"  # X0 X1 + X2 X3
        "LDI X0\nINV\nOUT Y2\n"  # INV(NOT X0) = X0
    )
    for bits in itertools.product((0, 1), repeat=4):
        rig.mem.x[0:4] = bytes(bits)
        rig.scan()
        x0, x1, x2, x3 = bits
        assert rig.mem.y[0] == ((x0 | x1) & (x2 | x3)), bits
        assert rig.mem.y[1] == ((x0 & x1) | (x2 & x3)), bits
        assert rig.mem.y[2] == x0


def test_mps_mrd_mpp_branches() -> None:
    rig = Rig(
        "LD X0\nMPS\nAND X1\nOUT Y0\nMRD\nAND X2\nOUT Y1\nMPP\nANI X3\nOUT Y2\n"
        "LD X4\nMPS\nAND X5\nMPS\nAND X6\nOUT Y3\nMPP\nOUT Y4\nMPP\nOUT Y5\n"
    )
    for bits in itertools.product((0, 1), repeat=7):
        rig.mem.x[0:7] = bytes(bits)
        rig.scan()
        x = bits
        assert list(rig.mem.y[0:6]) == [
            x[0] & x[1],
            x[0] & x[2],
            x[0] & (1 - x[3]),
            x[4] & x[5] & x[6],
            x[4] & x[5],
            x[4],
        ], bits


def test_edge_contacts_fire_once_per_edge_per_instance() -> None:
    rig = Rig(
        "LDP X0\nOUT M0\nLDP X0\nOUT M1\nLDF X0\nOUT M2\n"
        "LD X1\nANDP X0\nOUT M3\nLD X2\nORP X0\nOUT M4\nLDP M8000\nOUT M5\n"
    )
    rig.mem.x[1] = 1
    seen = []
    for x0 in (0, 1, 1, 1, 0, 0, 1):
        rig.mem.x[0] = x0
        rig.scan()
        seen.append(tuple(rig.mem.m[0:6]))
    assert [s[0] for s in seen] == [0, 1, 0, 0, 0, 0, 1]
    assert [s[1] for s in seen] == [0, 1, 0, 0, 0, 0, 1]  # own edge memory
    assert [s[2] for s in seen] == [0, 0, 0, 0, 1, 0, 0]
    assert [s[3] for s in seen] == [0, 1, 0, 0, 0, 0, 1]
    assert [s[4] for s in seen] == [0, 1, 0, 0, 0, 0, 1]
    assert [s[5] for s in seen] == [1, 0, 0, 0, 0, 0, 0]  # LDP M8000: first scan only


def test_pls_plf_set_rst_mep_mef() -> None:
    rig = Rig(
        "LD X0\nPLS M0\nLD X0\nPLF M1\nLD X1\nSET Y0\nLD X2\nRST Y0\n"
        "LD X0\nMEP\nOUT M2\nLD X0\nMEF\nOUT M3\n"
    )
    got = []
    for x0 in (1, 1, 0, 0):
        rig.mem.x[0] = x0
        rig.scan()
        got.append(tuple(rig.mem.m[0:4]))
    assert got == [(1, 0, 1, 0), (0, 0, 0, 0), (0, 1, 0, 1), (0, 0, 0, 0)]
    rig.mem.x[1] = 1
    rig.scan()
    rig.mem.x[1] = 0
    rig.scan()
    assert rig.mem.y[0] == 1
    rig.mem.x[2] = 1
    rig.scan()
    assert rig.mem.y[0] == 0


def test_mov_dmov_low_word_first_and_raw_copy() -> None:
    rig = Rig(
        "LD M8000\nDMOV K100000 D10\nDMOV K-2 D20\nMOV K-1 D30\nMOV D30 R5\n"
        "DMOV D10 R10\nDMOV H12345678 D40\n"
    )
    rig.scan()
    d = rig.mem.d
    assert (d[10], d[11]) == (100000 - 65536, 1)  # 100000 = 1 * 65536 + 34464
    assert (d[20], d[21]) == (0xFFFE, 0xFFFF)
    assert d[30] == 0xFFFF and rig.mem.r[5] == 0xFFFF
    assert (rig.mem.r[10], rig.mem.r[11]) == (34464, 1)
    assert (d[40], d[41]) == (0x5678, 0x1234)
    assert rig.mem.get_s32("D", 10) == 100000


def test_dmov_overlapping_pairs() -> None:
    rig = Rig("LD M8000\nDMOVP D0 D1\n")
    rig.mem.d[0], rig.mem.d[1] = 7, 9
    rig.scan()
    assert (rig.mem.d[1], rig.mem.d[2]) == (7, 9)


def test_pulse_suffix_executes_once_per_rising_edge() -> None:
    rig = Rig("LD X0\nINCP D0\nLD X0\nINC D1\nLD X0\nMOVP D5 D6\n")
    rig.mem.x[0] = 1
    rig.mem.d[5] = 3
    rig.scan(5)
    assert (rig.mem.d[0], rig.mem.d[1]) == (1, 5)
    rig.mem.d[5] = 4
    rig.scan()
    assert rig.mem.d[6] == 3  # not re-executed while the drive stays ON
    rig.mem.x[0] = 0
    rig.scan()
    rig.mem.x[0] = 1
    rig.scan()
    assert (rig.mem.d[0], rig.mem.d[6]) == (2, 4)


@pytest.mark.parametrize(
    ("value", "expect"), [(3, (0, 0, 1)), (5, (0, 1, 0)), (7, (1, 0, 0)), (-1, (0, 0, 1))]
)
def test_cmp_sets_greater_equal_less(value: int, expect: tuple[int, int, int]) -> None:
    rig = Rig("LD X0\nCMP D0 K5 M10\nLD X0\nCMP D0 K5 Y010\n")
    rig.mem.x[0] = 1
    rig.mem.d[0] = value & 0xFFFF
    rig.scan()
    assert tuple(rig.mem.m[10:13]) == expect
    assert tuple(rig.mem.y[8:11]) == expect  # Y010-Y012 (octal) are indices 8-10
    rig.mem.x[0] = 0
    rig.mem.d[0] = 100
    rig.scan()
    assert tuple(rig.mem.m[10:13]) == expect  # drive OFF: results kept


def test_dcmp_32bit() -> None:
    rig = Rig("LD M8000\nDCMP D0 K65536 M0\n")
    rig.mem.set_s32("D", 0, 70000)
    rig.scan()
    assert tuple(rig.mem.m[0:3]) == (1, 0, 0)


def test_add_sub_flags_and_wrap() -> None:
    rig = Rig(
        "LD X0\nADD D0 K1 D1\nLD X1\nSUB D0 K1 D2\nLD X2\nADD D0 K-5 D3\n"
        "LD X3\nDADD D10 K1 D12\nLD X4\nDSUB D10 D14 D16\n"
    )
    m, d = rig.mem.m, rig.mem.d
    d[0] = 32767
    rig.mem.x[0] = 1
    rig.scan()
    assert d[1] == 0x8000 and (m[8020], m[8021], m[8022]) == (0, 0, 1)  # 32767+1 wraps
    rig.mem.x[0] = 0
    d[0] = 0x8000  # -32768
    rig.mem.x[1] = 1
    rig.scan()
    assert d[2] == 32767 and (m[8020], m[8021], m[8022]) == (0, 1, 0)
    rig.mem.x[1] = 0
    d[0] = 5
    rig.mem.x[2] = 1
    rig.scan()
    assert d[3] == 0 and (m[8020], m[8021], m[8022]) == (1, 0, 0)
    rig.mem.x[2] = 0
    rig.mem.set_s32("D", 10, 2147483647)
    rig.mem.x[3] = 1
    rig.scan()
    assert (d[12], d[13]) == (0, 0x8000) and m[8022] == 1
    rig.mem.x[3] = 0
    rig.mem.set_s32("D", 10, 100000)
    rig.mem.set_s32("D", 14, 300000)
    rig.mem.x[4] = 1
    rig.scan()
    assert rig.mem.get_s32("D", 16) == -200000 and m[8021] == 0


def test_inc_dec_wrap_16_and_32() -> None:
    rig = Rig("LD X0\nINCP D0\nLD X0\nDECP D1\nLD X0\nDINCP D2\nLD X0\nDDECP D4\n")
    d = rig.mem.d
    d[0], d[1] = 32767, 0x8000
    rig.mem.set_s32("D", 2, 2147483647)
    rig.mem.set_s32("D", 4, 0)
    rig.mem.x[0] = 1
    rig.scan()
    assert d[0] == 0x8000 and d[1] == 32767
    assert rig.mem.get_s32("D", 2) == -2147483648
    assert (d[4], d[5]) == (0xFFFF, 0xFFFF)


def test_rst_word_and_zrst() -> None:
    rig = Rig(
        "LD X0\nRST D7\nLD X1\nZRST M3 M6\nLD X1\nZRST D0 D2\nLD X1\nZRSTP Y000 Y007\n"
        "LD X2\nZRST C198 C199\nLD X2\nZRST C200 C201\n"
    )
    mem = rig.mem
    mem.d[0:8] = mem.d.__class__("H", [9] * 8)
    mem.m[0:10] = bytes([1] * 10)
    mem.y[0:9] = bytes([1] * 9)
    mem.cs[198:202] = bytes([1] * 4)
    mem.cn16[198], mem.cn16[199], mem.c32[0], mem.c32[1] = 4, 5, -6, 7
    mem.x[0] = mem.x[1] = mem.x[2] = 1
    rig.scan()
    assert list(mem.d[0:8]) == [0, 0, 0, 9, 9, 9, 9, 0]
    assert list(mem.m[0:10]) == [1, 1, 1, 0, 0, 0, 0, 1, 1, 1]
    assert list(mem.y[0:9]) == [0] * 8 + [1]  # Y000-Y007 are 8 outputs; Y010 stays
    assert list(mem.cs[198:202]) == [0] * 4
    assert (mem.cn16[198], mem.cn16[199], mem.c32[0], mem.c32[1]) == (0, 0, 0, 0)


CMPS: dict[str, Callable[[int, int], bool]] = {
    "=": operator.eq,
    "<>": operator.ne,
    ">": operator.gt,
    "<": operator.lt,
    ">=": operator.ge,
    "<=": operator.le,
}


@pytest.mark.parametrize("op", list(CMPS))
def test_comparison_contacts_16_and_32(op: str) -> None:
    rig = Rig(
        f"LD{op} D0 K5\nOUT M0\nLD X0\nAND{op} D0 K5\nOUT M1\nLDI X0\nOR{op} D0 K5\nOUT M2\n"
        f"LDD{op} D10 K70000\nOUT M3\nLD X0\nANDD{op} D10 D12\nOUT M4\n"
        f"LDD{op} D10 K0\nOUT M5\nLD{op} K-1 D0\nOUT M6\n"
    )
    rig.mem.x[0] = 1
    rig.mem.set_s32("D", 12, -3)
    for v in (-1, 4, 5, 6):
        for v32 in (-3, 69999, 70000, 70001, 0, 65536, -65536, 1):
            rig.mem.d[0] = v & 0xFFFF
            rig.mem.set_s32("D", 10, v32)
            rig.scan()
            want = CMPS[op](v, 5)
            assert (rig.mem.m[0], rig.mem.m[1], rig.mem.m[2]) == (want, want, want), (op, v)
            assert rig.mem.m[3] == CMPS[op](v32, 70000), (op, v32)
            assert rig.mem.m[4] == CMPS[op](v32, -3), (op, v32)
            assert rig.mem.m[5] == CMPS[op](v32, 0), (op, v32)
            assert rig.mem.m[6] == CMPS[op](-1, v), (op, v)


_CONTACTS = ("AND", "ANI", "OR", "ORI", "ANDP", "ANDF", "ORP", "ORF")


@settings(max_examples=80, deadline=None)
@given(
    rungs=st.lists(
        st.tuples(
            st.sampled_from(("LD", "LDI", "LDP", "LDF")),
            st.integers(0, 3),
            st.lists(st.tuples(st.sampled_from(_CONTACTS), st.integers(0, 3)), max_size=6),
            st.integers(0, 3),  # the AND after the first output
        ),
        min_size=1,
        max_size=5,
    ),
    inputs=st.lists(st.tuples(*[st.integers(0, 1)] * 4), min_size=1, max_size=6),
)
def test_contact_chains_match_a_left_to_right_reference(
    rungs: list[tuple[str, int, list[tuple[str, int]], int]],
    inputs: list[tuple[int, int, int, int]],
) -> None:
    """Random rungs (a load, up to six AND/OR contacts of every kind, OUT, then AND + OUT after
    the output) scanned over random inputs: every output equals a reference evaluation, left to
    right, with one edge memory per edge-contact instance (cleared at RUN)."""
    lines = []
    for n, (load, dev, contacts, after) in enumerate(rungs):
        lines.append(f"{load} X{dev}")
        lines += [f"{c} X{d}" for c, d in contacts]
        lines += [f"OUT Y{n}", f"AND X{after}", f"OUT M{n}"]
    rig = Rig("\n".join(lines) + "\n")
    prev: dict[tuple[int, int], int] = {}  # (rung, contact position) -> device at last scan

    def value(kind: str, x: tuple[int, ...], d: int, key: tuple[int, int]) -> int:
        v, was = x[d], prev.get(key, 0)
        prev[key] = v
        if kind.endswith("P"):
            return int(v and not was)
        if kind.endswith("F"):
            return int(was and not v)
        return int(not v) if kind.endswith("I") else v

    for x in inputs:
        rig.mem.x[0:4] = bytes(x)
        rig.scan()
        for n, (load, dev, contacts, after) in enumerate(rungs):
            acc = value(load, x, dev, (n, -1))
            for k, (c, d) in enumerate(contacts):
                v = value(c, x, d, (n, k))
                acc = acc & v if c.startswith("AN") else acc | v
            assert rig.mem.y[n] == acc, (n, x)
            assert rig.mem.m[n] == acc & x[after], (n, x)
