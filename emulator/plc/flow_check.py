"""Load-time rules for the program-flow instructions: CJ/labels, CALL/SRET after FEND,
FOR/NEXT, STL/RET. A program that breaks one is refused with file, line and the rule, so the
compiler (compiler/flow.py) can turn every jump, loop and state section into nested Python
blocks and functions.

The dialect's rules (docs/il.md "Program flow"): a CJ jumps forward to a label in the same
part of the program (the main program or its own subroutine); jumps, FOR/NEXT loops, STL
sections and subroutines nest and never cross; subroutines (P<n> ... SRET) follow the only
FEND; CALL nests at most 5 deep and never recursively; FOR/NEXT nest at most 5 deep.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from cellspec.errors import ProgramError
from emulator.plc.instructions import Group
from emulator.plc.operands import Operand


class Instruction(Protocol):
    """What these checks read of il.Instruction (a Protocol: il.py imports this module)."""

    @property
    def mnemonic(self) -> str: ...
    @property
    def base(self) -> str: ...
    @property
    def group(self) -> Group: ...
    @property
    def operands(self) -> tuple[Operand, ...]: ...
    @property
    def file(self) -> str: ...
    @property
    def line(self) -> int: ...
    @property
    def column(self) -> int: ...


CALL_DEPTH = 5  # FX3U: subroutine calls nest 5 deep (programming manual, CALL)
FOR_DEPTH = 5  # FX3U: FOR/NEXT nest 5 deep (programming manual, FOR)


def _err(inst: Instruction, reason: str) -> ProgramError:
    return ProgramError(reason, file=inst.file, line=inst.line, column=inst.column)


def check_flow(instructions: Sequence[Instruction], file: str) -> None:
    """Raise ProgramError for the first program-flow rule the program breaks."""
    del file  # every instruction knows its file
    labels: dict[int, int] = {}
    fend: int | None = None
    for i, inst in enumerate(instructions):
        if inst.group is Group.LABEL:
            n = inst.operands[0].value
            if n in labels:
                first = instructions[labels[n]]
                raise _err(inst, f"label P{n} defined twice (first at line {first.line})")
            labels[n] = i
        elif inst.base == "FEND":
            if fend is not None:
                raise _err(inst, f"a second FEND (the first is at line {instructions[fend].line})")
            fend = i
    end = len(instructions)
    spans: list[tuple[int, int, Instruction, str]] = []  # (start, stop, opener, what)
    # subroutines: after FEND, each from its label to its SRET
    subs: dict[int, tuple[int, int]] = {}  # label number -> (label index, SRET index)
    region_of: list[int] = [-1] * end  # -1 main program, else the subroutine's label number
    if fend is not None:
        current: int | None = None
        for i in range(fend + 1, end):
            inst = instructions[i]
            if inst.group is Group.LABEL and current is None:
                current = inst.operands[0].value
                subs[current] = (i, -1)
            elif inst.base == "SRET":
                if current is None:
                    raise _err(inst, "SRET outside a subroutine (P<n> ... SRET after FEND)")
                subs[current] = (subs[current][0], i)
                spans.append((subs[current][0], i, instructions[subs[current][0]], "subroutine"))
                region_of[i] = current
                current = None
                continue
            elif current is None and inst.group is not Group.END:
                raise _err(
                    inst,
                    f"{inst.mnemonic} after FEND outside a subroutine "
                    "(only P<n> ... SRET blocks may follow FEND)",
                )
            if current is not None:
                region_of[i] = current
        if current is not None:
            head = instructions[subs[current][0]]
            raise _err(head, f"subroutine P{current} has no SRET")
    for i, inst in enumerate(instructions):
        if inst.base == "SRET" and (fend is None or i < fend):
            raise _err(inst, "SRET outside a subroutine (P<n> ... SRET after FEND)")
    # CJ and CALL targets
    calls: dict[int, set[int]] = {}  # caller region -> called subroutines
    for i, inst in enumerate(instructions):
        if inst.base not in ("CJ", "CALL"):
            continue
        n = inst.operands[0].value
        if n not in labels:
            raise _err(inst, f"{inst.mnemonic} P{n}: no label P{n} in the program")
        target = labels[n]
        if inst.base == "CALL":
            if n not in subs or subs[n][0] != target:
                raise _err(inst, f"CALL P{n}: P{n} is not a subroutine (P{n} ... SRET after FEND)")
            calls.setdefault(region_of[i], set()).add(n)
            continue
        if n in subs and subs[n][0] == target:
            raise _err(inst, f"CJ P{n}: P{n} heads a subroutine (use CALL)")
        if target < i:
            raise _err(
                inst,
                f"CJ P{n}: a backward jump (to line {instructions[target].line}) is not modelled",
            )
        if region_of[target] != region_of[i]:
            raise _err(inst, f"CJ P{n}: the label is in another part of the program")
        spans.append((i, target, inst, f"the CJ P{n}"))
    _check_calls(calls, subs, instructions)
    # FOR/NEXT and STL/RET
    loops: list[int] = []
    stl: int | None = None
    for i, inst in enumerate(instructions):
        base = inst.base
        if base == "FOR":
            if stl is not None:
                raise _err(inst, "FOR inside an STL section is not modelled")
            if len(loops) == FOR_DEPTH:
                raise _err(inst, f"FOR nested deeper than {FOR_DEPTH}")
            loops.append(i)
        elif base == "NEXT":
            if not loops:
                raise _err(inst, "NEXT without FOR")
            start = loops.pop()
            spans.append((start, i, instructions[start], "the FOR"))
        elif base == "STL":
            if region_of[i] != -1:
                raise _err(inst, "STL inside a subroutine (the FX3U refuses it)")
            if stl is None:
                stl = i
        elif base == "RET":
            if stl is None:
                raise _err(inst, "RET without an STL section")
            spans.append((stl, i, instructions[stl], "the STL section"))
            stl = None
        elif base in ("FEND", "END", "SRET"):
            if loops:
                raise _err(instructions[loops[-1]], "FOR without NEXT")
            if stl is not None and base != "SRET":
                raise _err(instructions[stl], "STL section without RET")
    if loops:
        raise _err(instructions[loops[-1]], "FOR without NEXT")
    if stl is not None:
        raise _err(instructions[stl], "STL section without RET")
    _check_nesting(spans)


def _check_calls(
    calls: dict[int, set[int]], subs: dict[int, tuple[int, int]], insts: Sequence[Instruction]
) -> None:
    def depth(n: int, path: tuple[int, ...]) -> int:
        if n in path:
            head = insts[subs[n][0]]
            raise _err(head, f"subroutine P{n} calls itself (recursion is not allowed)")
        return 1 + max((depth(c, (*path, n)) for c in calls.get(n, ())), default=0)

    for n in sorted(calls.get(-1, ())):
        if depth(n, ()) > CALL_DEPTH:
            head = insts[subs[n][0]]
            raise _err(head, f"CALL P{n} nests subroutines deeper than {CALL_DEPTH}")


def _check_nesting(spans: list[tuple[int, int, Instruction, str]]) -> None:
    ordered = sorted(spans, key=lambda s: (s[0], -s[1]))
    for k, (_a1, b1, _i1, w1) in enumerate(ordered):
        for a2, b2, i2, w2 in ordered[k + 1 :]:
            if a2 > b1:
                break
            if b2 > b1:
                raise _err(
                    i2, f"{w2} crosses {w1} at line {_i1.line}: jumps, loops and sections must nest"
                )
