"""CJ/labels, CALL/SRET after FEND, FOR/NEXT, STL/RET: what runs, and what is refused at load
(each refusal names file, line and the rule). Expectations from the FX3U manual's semantics."""

from __future__ import annotations

import pytest

from cellspec.errors import ProgramError
from emulator.plc.cpu import FX3UCpu
from emulator.plc.il import parse_program

MS = 1_000_000


class Rig:
    def __init__(self, text: str) -> None:
        self.cpu = FX3UCpu()
        self.cpu.load_program(text, file="t.il")
        self.cpu.run()
        self.mem = self.cpu.memory
        self.now_ns = 0

    def scan(self, n: int = 1) -> None:
        for _ in range(n):
            self.cpu.scan(self.now_ns, MS)
            self.now_ns += MS


def refuse(text: str) -> ProgramError:
    with pytest.raises(ProgramError) as info:
        parse_program(text, file="t.il")
    return info.value


def test_cj_skips_to_its_label_while_on_and_skipped_coils_hold() -> None:
    rig = Rig("LD X0\nCJ P5\nLD X1\nOUT Y0\nLD M8000\nINC D0\nP5\nLD M8000\nINC D1\n")
    rig.mem.x[1] = 1
    rig.scan()
    assert (rig.mem.y[0], rig.mem.d[0], rig.mem.d[1]) == (1, 1, 1)
    rig.mem.x[0], rig.mem.x[1] = 1, 0  # jump: Y000 is not executed, so it stays ON
    rig.scan(2)
    assert (rig.mem.y[0], rig.mem.d[0], rig.mem.d[1]) == (1, 1, 3)


def test_cjp_jumps_only_in_the_scan_of_the_rising_edge() -> None:
    rig = Rig("LD X0\nCJP P1\nLD M8000\nINC D0\nP1\n")
    rig.mem.x[0] = 1
    rig.scan(3)
    assert rig.mem.d[0] == 2


def test_for_next_repeats_and_nests() -> None:
    rig = Rig("FOR K3\nFOR D10\nLD M8000\nINC D0\nNEXT\nLD M8000\nINC D1\nNEXT\n")
    rig.mem.d[10] = 4
    rig.scan()
    assert (rig.mem.d[0], rig.mem.d[1]) == (12, 3)
    rig.mem.d[10] = 0  # a count below 1 runs once (FX3U)
    rig.scan()
    assert (rig.mem.d[0], rig.mem.d[1]) == (15, 6)


def test_call_runs_the_subroutine_after_fend_and_callp_on_the_edge() -> None:
    rig = Rig(
        "LD X0\nCALL P10\nLD X1\nCALLP P11\nLD M8000\nINC D2\nFEND\n"
        "P10\nLD M8000\nINC D0\nCALL P11\nSRET\nP11\nLD M8000\nINC D1\nSRET\nEND\n"
    )
    rig.mem.x[0] = 1
    rig.scan(2)
    assert (rig.mem.d[0], rig.mem.d[1], rig.mem.d[2]) == (2, 2, 2)
    rig.mem.x[0], rig.mem.x[1] = 0, 1
    rig.scan(3)
    assert (rig.mem.d[0], rig.mem.d[1], rig.mem.d[2]) == (2, 3, 5)


def test_stl_states_step_and_an_inactive_state_drops_its_coils() -> None:
    rig = Rig(
        "LD M8002\nSET S0\n"
        "STL S0\nOUT Y0\nLD X0\nSET S20\n"
        "STL S20\nOUT Y1\nOUT T0 K2\nLD T0\nSET S21\n"
        "STL S21\nLD X1\nOUT S0\n"
        "RET\nLD M8000\nOUT Y7\n"
    )
    rig.scan()
    assert (rig.mem.s[0], rig.mem.y[0], rig.mem.y[1], rig.mem.y[7]) == (1, 1, 0, 1)
    rig.mem.x[0] = 1
    rig.scan()  # S0 -> S20: the transfer resets S0; S20's STL comes later: it runs now
    assert (rig.mem.s[0], rig.mem.s[20], rig.mem.y[1]) == (0, 1, 1)
    rig.mem.x[0] = 0
    rig.scan()
    assert (rig.mem.y[0], rig.mem.y[1]) == (0, 1)  # S0's coil OFF with its state
    scans = 2
    while not rig.mem.s[21]:
        rig.scan()
        scans += 1
    assert scans == 201  # timing starts at S20's first scan; +1 ms per scan after it: 200 ms
    assert (rig.mem.s[20], rig.mem.y[1]) == (0, 1)  # the transfer scan still ran S20's OUT
    rig.scan()
    assert rig.mem.y[1] == 0 and rig.mem.tn[0] == 0  # S20 inactive: coil and timer reset
    rig.mem.x[1] = 1
    rig.scan()
    assert (rig.mem.s[21], rig.mem.s[0]) == (0, 1)


def test_s500_and_up_are_latched_s0_to_s499_are_not() -> None:
    rig = Rig("LD M8000\nOUT Y0\n")
    rig.mem.s[499], rig.mem.s[500], rig.mem.s[999], rig.mem.s[1000] = 1, 1, 1, 1
    rig.cpu.power_off()
    rig.cpu.power_on()
    assert list(rig.mem.s[i] for i in (499, 500, 999, 1000)) == [0, 1, 1, 1]


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("LD X0\nCJ P7\nLD X1\nOUT Y0\n", 2, "no label P7"),
        ("P3\nLD X0\nOUT Y0\nLD X1\nCJ P3\n", 5, "backward jump"),
        ("LD X0\nCALL P10\nFEND\nP10\nLD X1\nOUT Y0\n", 4, "has no SRET"),
        ("LD X0\nCALL P10\nP10\nLD X1\nOUT Y0\n", 2, "not a subroutine"),
        ("FOR K3\nLD X0\nOUT Y0\n", 1, "FOR without NEXT"),
        ("LD X0\nOUT Y0\nNEXT\n", 3, "NEXT without FOR"),
        ("STL M0\nOUT Y0\nRET\n", 1, "expected a state S0-S4095"),
        ("STL S20\nOUT Y0\n", 1, "STL section without RET"),
        ("LD X0\nOUT Y0\nRET\n", 3, "RET without an STL"),
        ("P1\nP1\n", 2, "defined twice"),
        ("LD X0\nCJ P1\nFOR K2\nP1\nNEXT\n", 3, "must nest"),
        ("LD X0\nCALL P1\nFEND\nP1\nLD X0\nCALL P1\nSRET\n", 4, "calls itself"),
        ("LD X0\nSFTL X1 M0 K4 K5\n", 2, "longer than the bit run"),
        ("LD X0\nBMOV D7990 D0 K20\n", 2, "runs past"),
        ("LD X0\nMUL D0 D1 D7999\n", 2, "needs the 2 words"),
        ("LD X0\nDEADD M0 E1 D0\n", 2, "M is not allowed here"),
        ("LD X0\nMOV E1.5 D0\n", 2, "only allowed in float instructions"),
        ("LD X0\nEADD E1 E2 D0\n", 2, "unknown or unsupported"),
    ],
)
def test_malformed_programs_are_refused_at_load(text: str, line: int, words: str) -> None:
    err = refuse(text)
    assert err.file == "t.il" and err.line == line, str(err)
    assert words in err.reason, str(err)


def test_a_program_without_flow_compiles_as_before() -> None:
    # the shipped program keeps the straight-line scan (no flow blocks, no subroutines)
    from emulator.cell import default_program

    cpu = FX3UCpu()
    cpu.load_program(default_program(), file="palletizer.il")
    assert cpu.program_source is not None
    assert "def _s" not in cpu.program_source and "sb = " not in cpu.program_source
