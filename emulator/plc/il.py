"""IL program parser: text -> checked instructions, each with file, line and column.

One instruction per line: a mnemonic, then its operands separated by blanks; `;` starts a
comment; blank lines are ignored; case does not matter. Every operand is checked against the
FX3U operand rules (operands.py), and the rung structure (LD/ANB/ORB blocks, the MPS stack of
depth 11) is checked as a whole, so a program that parses runs without structural surprises.
The first problem found is raised as ProgramError(file, line, column, reason); docs/il.md is
the prose description of the dialect.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

from cellspec.devices import C32_FIRST, word_exists
from cellspec.errors import ProgramError
from emulator.plc.flow_check import check_flow
from emulator.plc.instructions import Group, Spec, lookup
from emulator.plc.operands import (
    LABEL_COUNT,
    Operand,
    OperandError,
    bit_run_problem,
    resolve_operand,
)

MPS_DEPTH = 11  # FX3U: MPS may be nested 11 deep (programming manual, MPS/MRD/MPP)

_TOKEN_RE = re.compile(r"\S+")
_LABEL_RE = re.compile(r"^P(\d+)$", re.IGNORECASE)
LABEL_SPEC = Spec("P", Group.LABEL, ())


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
    step: int = 0  # the program step it starts at (steps_of: the FX3U's instruction sizes)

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
    check_flow(instructions, file)
    step = 0
    stepped = []
    for inst in instructions:
        stepped.append(replace(inst, step=step))
        step += steps_of(inst)
    return Program(file, text, tuple(stepped))


def steps_of(inst: Instruction) -> int:
    """The instruction's size in program steps, as the FX3U counts them (R: the programming
    manual's rule of thumb): a basic instruction 1 step (OUT T and 16-bit OUT C 3, 32-bit OUT C
    5, PLS/PLF 2, a label 1), an applied instruction 1 step plus 2 per operand (4 per operand
    in its 32-bit D form); comparison contacts count as applied instructions."""
    base, n = inst.base, len(inst.operands)
    if inst.group is Group.LABEL:
        return 1
    if base == "OUT" and n == 2:
        return 5 if inst.operands[0].value >= C32_FIRST and inst.operands[0].kind == "CS" else 3
    if base in ("PLS", "PLF"):
        return 2
    if inst.group in (Group.LOAD, Group.SERIES, Group.PARALLEL) and inst.spec.roles == ("bit_in",):
        return 1
    if base in ("OUT", "SET", "RST", "STL") or not inst.spec.roles:
        return 1
    return 1 + n * (4 if inst.wide else 2)


def _parse_line(tokens: list[tuple[str, int]], file: str, line: int, index: int) -> Instruction:
    word, col = tokens[0]
    mnemonic = word.upper()
    label = _LABEL_RE.match(mnemonic)
    if label is not None:
        number = int(label.group(1))
        if number >= LABEL_COUNT or len(tokens) > 1:
            bad = tokens[1][1] if len(tokens) > 1 else col
            raise ProgramError(
                f"label {word!r}: a pointer P0-P{LABEL_COUNT - 1} stands alone on its line",
                file=file,
                line=line,
                column=bad,
            )
        op = Operand(word, col, "P", number)
        return Instruction(mnemonic, LABEL_SPEC, False, False, (op,), file, line, col, index)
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
            operands.append(
                resolve_operand(
                    text, ocol, role, op_wide, digits_ok=spec.digits, indexed_ok=spec.indexed
                )
            )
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
    if base in ("SFTL", "SFTR"):
        _src, dst, n1, n2 = ops
        if n2.value > n1.value:
            raise _fail(inst, f"shift count {n2.text} is longer than the bit run {n1.text}", n2)
        problem = bit_run_problem(dst.kind, dst.value, n1.value)
        if problem is not None:
            raise _fail(inst, f"{dst.text} x {n1.value}: {problem}", n1)
    if base in ("BMOV", "FMOV"):
        n_words = ops[2].value * (2 if inst.wide else 1)
        for run in ops[:2] if base == "BMOV" else ops[1:2]:
            end = run.value + n_words - 1
            name = "T" if run.kind == "TN" else run.kind
            if (run.kind == "D" and run.value < 8000 <= end) or not word_exists(run.kind, end):
                raise _fail(inst, f"{run.text} + {n_words} words runs past {name}'s range", ops[2])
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
        elif g in (Group.LABEL, Group.FLOW):
            if blocks or mps or (live and not after_out):
                raise err(inst, f"{name} inside an unfinished rung (it must stand between rungs)")
            live, after_out = False, False
        elif g is Group.STL:
            if blocks or mps or (live and not after_out):
                raise err(inst, f"{name} inside an unfinished rung (it must stand between rungs)")
            live, after_out = True, True  # the state's bus: an output or an LD may follow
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
