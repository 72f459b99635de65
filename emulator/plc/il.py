"""IL program parser: text -> checked instructions, each with file, line and column.

One instruction per line: a mnemonic, then its operands separated by blanks; `;` starts a
comment; blank lines are ignored; case does not matter. Every operand is checked against the
FX3U operand rules (il_spec.py), and the rung structure (LD/ANB/ORB blocks, the MPS stack of
depth 11) is checked as a whole, so a program that parses runs without structural surprises.
The first problem found is raised as ProgramError(file, line, column, reason); docs/il.md is
the prose description of the dialect.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from cellspec.devices import C32_FIRST, word_exists
from cellspec.errors import ProgramError
from emulator.plc.instructions import (
    Group,
    Operand,
    OperandError,
    Spec,
    bit_run_problem,
    lookup,
    resolve_operand,
)

MPS_DEPTH = 11  # FX3U: MPS may be nested 11 deep (programming manual, MPS/MRD/MPP)

_TOKEN_RE = re.compile(r"\S+")


@dataclass(frozen=True, slots=True)
class Instruction:
    """One parsed instruction. `index` is its position among the program's instructions
    (NOP and END included), stable for a given program text; `column` is the mnemonic's."""

    mnemonic: str
    spec: Spec
    wide: bool
    pulse: bool
    operands: tuple[Operand, ...]
    file: str
    line: int
    column: int
    index: int

    @property
    def base(self) -> str:
        return self.spec.base

    @property
    def group(self) -> Group:
        return self.spec.group


@dataclass(frozen=True, slots=True)
class Program:
    file: str
    text: str
    instructions: tuple[Instruction, ...]


def parse_program(text: str, *, file: str = "<program>") -> Program:
    """Parse and check a whole program. Raises ProgramError for the first bad line.

    END is optional (an implicit END follows the last line); nothing but comments and blank
    lines may follow an explicit END.
    """
    instructions: list[Instruction] = []
    for line_no, raw in enumerate(text.splitlines(), start=1):
        code = raw.split(";", 1)[0]
        tokens = [(m.group(0), m.start() + 1) for m in _TOKEN_RE.finditer(code)]
        if not tokens:
            continue
        instructions.append(_parse_line(tokens, file, line_no, len(instructions)))
    _check_structure(instructions, file)
    return Program(file, text, tuple(instructions))


def _parse_line(tokens: list[tuple[str, int]], file: str, line: int, index: int) -> Instruction:
    word, col = tokens[0]
    mnemonic = word.upper()
    found = lookup(mnemonic)
    if found is None:
        raise ProgramError(
            f"unknown or unsupported instruction {word!r}", file=file, line=line, column=col
        )
    spec, wide, pulse = found
    args = tokens[1:]
    roles = list(spec.roles)
    if spec.base == "OUT" and args and args[0][0].upper()[:1] in ("T", "C"):
        roles.append("preset")  # OUT T5 K10, OUT C200 D0
    if len(args) != len(roles):
        if len(args) > len(roles):
            bad_col = args[len(roles)][1]
        else:
            # one past the last character: where the missing operand belongs
            last_word, last_col = args[-1] if args else (word, col)
            bad_col = last_col + len(last_word)
        plural = "operand" if len(roles) == 1 else "operands"
        raise ProgramError(
            f"{mnemonic} takes {len(roles)} {plural}, got {len(args)}",
            file=file,
            line=line,
            column=bad_col,
        )
    operands: list[Operand] = []
    for i, ((text, ocol), role) in enumerate(zip(args, roles, strict=True)):
        op_wide = wide
        if role == "preset":
            op_wide = operands[0].kind == "CS" and operands[0].value >= C32_FIRST
        try:
            operands.append(resolve_operand(text, ocol, role, op_wide, digits_ok=spec.digits))
        except OperandError as exc:
            raise ProgramError(
                f"{mnemonic} operand {i + 1}: {exc}", file=file, line=line, column=ocol
            ) from None
    inst = Instruction(mnemonic, spec, wide, pulse, tuple(operands), file, line, col, index)
    _check_operand_rules(inst)
    return inst


def _fail(inst: Instruction, reason: str, op: Operand | None = None) -> ProgramError:
    column = op.column if op is not None else inst.column
    return ProgramError(f"{inst.mnemonic}: {reason}", file=inst.file, line=inst.line, column=column)


def _check_operand_rules(inst: Instruction) -> None:
    """Rules that involve more than one operand, or a value's range."""
    ops = inst.operands
    base = inst.base
    if base == "OUT" and len(ops) == 2:
        target, preset = ops
        if preset.is_const and preset.value < 0:
            if target.kind == "TS":
                raise _fail(inst, f"timer preset {preset.text} must be K0-K32767", preset)
            if target.kind == "CS" and target.value < C32_FIRST:
                raise _fail(inst, f"16-bit counter preset {preset.text} must be K0-K32767", preset)
    if base == "ZRST":
        a, b = ops
        if a.kind != b.kind:
            raise _fail(inst, f"{a.text} and {b.text} must be the same device kind", b)
        if a.value > b.value:
            raise _fail(inst, f"range start {a.text} is after its end {b.text}", b)
        if a.kind == "CS" and a.value < C32_FIRST <= b.value:
            raise _fail(inst, "a range may not mix 16-bit (C0-C199) and 32-bit counters", b)
        if a.kind in ("M", "D") and (a.value < 8000 <= b.value):
            raise _fail(inst, "a range may not run from general into special devices", b)
    if base in ("FROM", "TO"):
        dev, count = ops[2], ops[3]
        words = count.value * (2 if inst.wide else 1)
        if dev.is_const and count.value != 1:
            raise _fail(inst, "a constant source can only be sent with a count of K1", count)
        if dev.is_digits:
            # each transferred value takes the next group of 4n bits (K4M400 K2: M400-M415,
            # M416-M431), so the whole run of count x 4n bits must exist
            problem = bit_run_problem(dev.bit_kind, dev.value, count.value * dev.bit_count)
            if problem is not None:
                raise _fail(inst, f"{dev.text} x {count.value}: {problem}", count)
        elif not dev.is_const:
            if dev.kind not in ("D", "R"):
                raise _fail(
                    inst, f"{dev.text}: FROM/TO transfer D, R or digit-designated bits (K4M0)", dev
                )
            last = dev.value + words - 1
            if (dev.kind == "D" and dev.value < 8000 <= last) or not word_exists(dev.kind, last):
                raise _fail(inst, f"{dev.text} + {words} words runs past the device range", count)


def _check_structure(instructions: list[Instruction], file: str) -> None:
    """The rung checks: what a ladder editor would refuse to convert."""
    live = False  # a contact result exists
    after_out = False  # the last logic instruction was an output
    blocks = 0  # LD-started blocks waiting for ANB/ORB
    mps = 0
    ended = False

    def err(inst: Instruction, reason: str) -> ProgramError:
        return ProgramError(reason, file=file, line=inst.line, column=inst.column)

    for inst in instructions:
        g, name = inst.group, inst.mnemonic
        if ended:
            raise err(inst, f"{name} after END (END must be the last instruction)")
        if g is Group.LOAD:
            if live and not after_out:
                blocks += 1
            elif mps:
                raise err(
                    inst, f"{name} starts a new rung while an MPS branch is open (missing MPP)"
                )
            live, after_out = True, False
        elif g is Group.SERIES:
            if not live:
                raise err(inst, f"{name} has no contact before it (a rung starts with LD)")
            after_out = False
        elif g in (Group.PARALLEL, Group.MODIFY):
            if not live or after_out:
                raise err(inst, f"{name} must follow a contact, not start a rung or an output")
        elif g is Group.BLOCK:
            if blocks == 0 or after_out:
                raise err(inst, f"{name} needs two LD-started blocks to join")
            blocks -= 1
        elif g is Group.STACK:
            if blocks:
                raise err(inst, f"{name} inside an unfinished LD block (missing ANB/ORB)")
            if name == "MPS":
                if not live:
                    raise err(inst, "MPS has no contact result to store")
                if mps == MPS_DEPTH:
                    raise err(inst, f"MPS nested deeper than {MPS_DEPTH} (stack overflow)")
                mps += 1
            else:
                if mps == 0:
                    raise err(inst, f"{name} without a matching MPS (stack underflow)")
                if name == "MPP":
                    mps -= 1
                live, after_out = True, False
        elif g is Group.OUTPUT:
            if not live:
                raise err(inst, f"{name} has no drive condition (a rung starts with LD)")
            if blocks:
                raise err(inst, f"{name}: an LD block is not joined (missing ANB/ORB)")
            after_out = True
        elif g is Group.END:
            ended = True
        closing = g is Group.END or inst is instructions[-1]
        if closing and (blocks or mps or (live and not after_out)):
            if mps:
                what = "an MPS without MPP"
            elif blocks:
                what = "an unjoined LD block"
            else:
                what = "contacts with no output"
            raise err(inst, f"program ends with {what}")
