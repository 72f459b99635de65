"""The IL dialect's instruction table (docs/il.md is its prose form).

Everything that decides which mnemonics exist lives here, as data: `_SPECS` lists each base
mnemonic with its operand roles and whether the D (32-bit) prefix and P (pulse-executed) suffix
apply; `lookup` finds a full mnemonic's Spec. What each role accepts is operands.py.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import Enum


class Group(Enum):
    """How an instruction takes part in the ladder logic (decides the rung checks)."""

    LOAD = "load"  # starts a contact chain: LD, LDI, LDP, LDF, LD=...
    SERIES = "series"  # AND-type contact (also allowed right after an output)
    PARALLEL = "parallel"  # OR-type contact
    BLOCK = "block"  # ANB, ORB
    STACK = "stack"  # MPS, MRD, MPP
    MODIFY = "modify"  # INV, MEP, MEF: operate on the result so far
    OUTPUT = "output"  # OUT, SET, RST, PLS, PLF and every applied instruction
    LABEL = "label"  # P<n>: a jump / subroutine destination (its own line)
    FLOW = "flow"  # NEXT, FEND, SRET, RET: program-structure lines without a drive
    STL = "stl"  # STL S<n>: a step-ladder state's bus (starts a rung like LD)
    NOP = "nop"
    END = "end"


@dataclass(frozen=True, slots=True)
class Spec:
    base: str
    group: Group
    roles: tuple[str, ...]
    allow_d: bool = False  # D prefix: 32-bit operation
    allow_p: bool = False  # P suffix: executes once on the drive's rising edge
    digits: bool = False  # src/dst operands may be KnX, KnY, KnM, KnS (digit designation)
    only_d: bool = False  # exists only as its D (32-bit) form: the float instructions DE...
    indexed: bool = False  # D/R word operands may carry an index register (D100Z0, R5V1)


# ---- the table ---------------------------------------------------------------------------
_CONTACT = ("bit_in",)
_SPECS: list[Spec] = [
    Spec("LD", Group.LOAD, _CONTACT),
    Spec("LDI", Group.LOAD, _CONTACT),
    Spec("LDP", Group.LOAD, _CONTACT),
    Spec("LDF", Group.LOAD, _CONTACT),
    Spec("AND", Group.SERIES, _CONTACT),
    Spec("ANI", Group.SERIES, _CONTACT),
    Spec("ANDP", Group.SERIES, _CONTACT),
    Spec("ANDF", Group.SERIES, _CONTACT),
    Spec("OR", Group.PARALLEL, _CONTACT),
    Spec("ORI", Group.PARALLEL, _CONTACT),
    Spec("ORP", Group.PARALLEL, _CONTACT),
    Spec("ORF", Group.PARALLEL, _CONTACT),
    Spec("ANB", Group.BLOCK, ()),
    Spec("ORB", Group.BLOCK, ()),
    Spec("MPS", Group.STACK, ()),
    Spec("MRD", Group.STACK, ()),
    Spec("MPP", Group.STACK, ()),
    Spec("INV", Group.MODIFY, ()),
    Spec("MEP", Group.MODIFY, ()),
    Spec("MEF", Group.MODIFY, ()),
    Spec("OUT", Group.OUTPUT, ("bit_out",)),  # OUT T/C take a second operand: the preset
    Spec("SET", Group.OUTPUT, ("bit_set",)),
    Spec("RST", Group.OUTPUT, ("rst",)),
    Spec("PLS", Group.OUTPUT, ("bit_pls",)),
    Spec("PLF", Group.OUTPUT, ("bit_pls",)),
    Spec("NOP", Group.NOP, ()),
    Spec("END", Group.END, ()),
    Spec("MOV", Group.OUTPUT, ("src", "dst"), allow_d=True, allow_p=True, digits=True),
    Spec("CMP", Group.OUTPUT, ("src", "src", "bit3"), allow_d=True, allow_p=True, digits=True),
    Spec("ZRST", Group.OUTPUT, ("zrst", "zrst"), allow_p=True),
    Spec("ADD", Group.OUTPUT, ("src", "src", "dst"), allow_d=True, allow_p=True, digits=True),
    Spec("SUB", Group.OUTPUT, ("src", "src", "dst"), allow_d=True, allow_p=True, digits=True),
    Spec("INC", Group.OUTPUT, ("dst",), allow_d=True, allow_p=True, digits=True),
    Spec("DEC", Group.OUTPUT, ("dst",), allow_d=True, allow_p=True, digits=True),
    Spec(
        "FROM",
        Group.OUTPUT,
        ("unit", "bfm", "dst", "count"),
        allow_d=True,
        allow_p=True,
        digits=True,
    ),
    Spec(
        "TO", Group.OUTPUT, ("unit", "bfm", "src", "count"), allow_d=True, allow_p=True, digits=True
    ),
    Spec("PLSY", Group.OUTPUT, ("src", "src", "pulse_y"), allow_d=True),
    Spec("DRVI", Group.OUTPUT, ("src", "src", "pulse_y", "dir"), allow_d=True),
    Spec("DRVA", Group.OUTPUT, ("src", "src", "pulse_y", "dir"), allow_d=True),
    Spec("PLSV", Group.OUTPUT, ("src", "pulse_y", "dir"), allow_d=True),
    # DSZR (FNC150) is a 16-bit-only instruction whose name happens to start with D.
    Spec("DSZR", Group.OUTPUT, ("dog", "zero", "pulse_y", "dir")),
    # ---- arithmetic and logic (FNC20-FNC29) ----
    Spec("MUL", Group.OUTPUT, ("src", "src", "dst2"), allow_d=True, allow_p=True, digits=True),
    Spec("DIV", Group.OUTPUT, ("src", "src", "dst2"), allow_d=True, allow_p=True, digits=True),
    Spec("WAND", Group.OUTPUT, ("src", "src", "dst"), allow_d=True, allow_p=True, digits=True),
    Spec("WOR", Group.OUTPUT, ("src", "src", "dst"), allow_d=True, allow_p=True, digits=True),
    Spec("WXOR", Group.OUTPUT, ("src", "src", "dst"), allow_d=True, allow_p=True, digits=True),
    Spec("NEG", Group.OUTPUT, ("dst",), allow_d=True, allow_p=True, digits=True),
    # ---- data moves and comparison (FNC10-FNC16) ----
    Spec("ZCP", Group.OUTPUT, ("src", "src", "src", "bit3"), allow_d=True, allow_p=True,
         digits=True),
    Spec("BMOV", Group.OUTPUT, ("run", "run", "n"), allow_p=True),
    Spec("FMOV", Group.OUTPUT, ("src", "run", "n"), allow_d=True, allow_p=True),
    # ---- bits ----
    Spec("ALT", Group.OUTPUT, ("bit_set",), allow_p=True),
    Spec("SFTL", Group.OUTPUT, ("bit_sft", "bit_set", "n", "n"), allow_p=True),
    Spec("SFTR", Group.OUTPUT, ("bit_sft", "bit_set", "n", "n"), allow_p=True),
    # ---- floating point: 32-bit IEEE single in a D/R pair, low word first ----
    Spec("FLT", Group.OUTPUT, ("src", "fdst"), allow_d=True, allow_p=True),
    Spec("INT", Group.OUTPUT, ("fsrc", "dst"), allow_d=True, allow_p=True),
    *(
        Spec(name, Group.OUTPUT, roles, allow_d=True, allow_p=True, only_d=True)
        for name, roles in (
            ("EADD", ("fsrc", "fsrc", "fdst")),
            ("ESUB", ("fsrc", "fsrc", "fdst")),
            ("EMUL", ("fsrc", "fsrc", "fdst")),
            ("EDIV", ("fsrc", "fsrc", "fdst")),
            ("SQR", ("fsrc", "fdst")),
            ("SIN", ("fsrc", "fdst")),
            ("COS", ("fsrc", "fdst")),
            ("TAN", ("fsrc", "fdst")),
            ("ASIN", ("fsrc", "fdst")),
            ("ACOS", ("fsrc", "fdst")),
            ("ATAN", ("fsrc", "fdst")),
            ("RAD", ("fsrc", "fdst")),
            ("DEG", ("fsrc", "fdst")),
            ("EMOV", ("fsrc", "fdst")),
            ("ECMP", ("fsrc", "fsrc", "bit3")),
            ("EZCP", ("fsrc", "fsrc", "fsrc", "bit3")),
        )
    ),
    # ---- program flow ----
    Spec("CJ", Group.OUTPUT, ("label",), allow_p=True),
    Spec("CALL", Group.OUTPUT, ("label",), allow_p=True),
    Spec("FOR", Group.FLOW, ("src",)),
    Spec("NEXT", Group.FLOW, ()),
    Spec("FEND", Group.FLOW, ()),
    Spec("SRET", Group.FLOW, ()),
    Spec("STL", Group.STL, ("state",)),
    Spec("RET", Group.FLOW, ()),
]  # fmt: skip

COMPARE_OPS = ("=", "<>", ">", "<", ">=", "<=")
for _lead, _group in (("LD", Group.LOAD), ("AND", Group.SERIES), ("OR", Group.PARALLEL)):
    for _op in COMPARE_OPS:
        _SPECS.append(Spec(_lead + _op, _group, ("src", "src"), allow_d=True, digits=True))

POSITIONING = frozenset({"PLSY", "DRVI", "DRVA", "PLSV", "DSZR"})
FLOAT_OPS = frozenset(
    {"EADD", "ESUB", "EMUL", "EDIV", "SQR", "SIN", "COS", "TAN", "ASIN", "ACOS", "ATAN", "RAD",
     "DEG", "EMOV", "ECMP", "EZCP"}
)  # fmt: skip


# word instructions whose D/R operands may be indexed (D100Z0); the rest refuse it
_INDEXED = frozenset(
    {"MOV", "CMP", "ZCP", "ADD", "SUB", "MUL", "DIV", "INC", "DEC", "NEG", "WAND", "WOR", "WXOR",
     "BMOV", "FMOV"}
)  # fmt: skip
_SPECS = [
    Spec(s.base, s.group, s.roles, s.allow_d, s.allow_p, s.digits, s.only_d, True)
    if s.base in _INDEXED
    else s
    for s in _SPECS
]


def lookup(mnemonic: str) -> tuple[Spec, bool, bool] | None:
    """(spec, wide, pulse) for a full mnemonic such as "DMOVP", "LDD>=", "DSZR", or None."""
    return _NAMES.get(mnemonic)


def _build_names() -> dict[str, tuple[Spec, bool, bool]]:
    names: dict[str, tuple[Spec, bool, bool]] = {}
    for spec in _SPECS:
        forms = [] if spec.only_d else [(False, False)]
        if spec.allow_d:
            forms.append((True, False))
        if spec.allow_p and not spec.only_d:
            forms.append((False, True))
        if spec.allow_d and spec.allow_p:
            forms.append((True, True))
        for wide, pulse in forms:
            base = spec.base
            if wide and base.startswith("W"):
                base = "D" + base[1:]  # the 32-bit word logic is DAND, DOR, DXOR (FNC26-28)
            elif wide:
                # comparison contacts put the D after LD/AND/OR: LDD=, ANDD>, ORD<>
                m = re.match(r"^(LD|AND|OR)([=<>]+)$", base)
                base = f"{m.group(1)}D{m.group(2)}" if m else "D" + base
            name = base + ("P" if pulse else "")
            if name in names:  # pragma: no cover - table consistency guard
                raise AssertionError(f"duplicate IL mnemonic {name}")
            names[name] = (spec, wide, pulse)
    return names


_NAMES = _build_names()
