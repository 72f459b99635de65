"""Compiling programs that use the program-flow instructions (CJ, CALL/SRET/FEND, FOR/NEXT,
STL/RET) into nested Python blocks and functions. flow_check has made sure they nest:

- `CJ Pn` (forward, checked) skips to its label while its drive is ON: the instructions up
  to `Pn` become an `if not a:` block (CJP: only in the scan of the drive's rising edge).
  Skipped outputs keep their state, skipped timers stop (FX3U: jumped-over coils are not
  executed).
- `FOR n` ... `NEXT` is a `for` loop, n times (n < 1 counts as 1, FX3U).
- Each subroutine `Pn` ... `SRET` after `FEND` is a function `_sn(dt)` defined beside the scan
  function; `CALL Pn` calls it (CALLP on the rising edge).
- `STL Sn` opens a state's bus `sb = s[n]`: every LD-started block up to the next STL or `RET`
  is ANDed with it, so an inactive state's OUT coils and timers are OFF and its SET/applied
  instructions do not run, as on the FX3U. `SET Sm` (or `OUT Sm`) inside the section transfers:
  Sm ON and the section's states OFF; the rest of the section still runs in this scan (its
  bus was taken at STL).

Programs without these instructions never come here: they compile exactly as before.
"""

from __future__ import annotations

from emulator.plc.compiler.expr import Emitter, read
from emulator.plc.compiler.ops import emit_applied
from emulator.plc.il import Instruction, Program
from emulator.plc.instructions import Group

FLOW_NAMES = frozenset({"CJ", "CALL", "FOR", "NEXT", "FEND", "SRET", "STL", "RET"})


def uses_flow(program: Program) -> bool:
    return any(i.base in FLOW_NAMES or i.group is Group.LABEL for i in program.instructions)


class _Flow:
    """The loop of program.compile_program, plus labels, jumps, loops, states, subroutines."""

    def __init__(self, em: Emitter) -> None:
        self.em = em
        self.blocks = 0
        self.mps = 0
        self.live = False
        self.after_out = False
        self.jumps: list[int] = []  # label numbers of the open CJ blocks, innermost last
        self.states: list[int] = []  # the STL states of the current section's bus
        self.after_stl = False
        self.after_fend = False
        self.sub: int | None = None  # the subroutine being compiled
        self.main: list[str] | None = None
        self.subs: list[tuple[int, list[str]]] = []

    def step(self, inst: Instruction) -> None:
        em, g, base = self.em, inst.group, inst.base
        em.comment(inst)
        if g is Group.LOAD:
            if self.live and not self.after_out:
                em.line(f"b{self.blocks} = a")
                self.blocks += 1
            self.live, self.after_out = True, False
            em.contact(inst, "=")
            if self.states:
                em.and_bus("sb")
        elif g is Group.SERIES:
            self.after_out = False
            em.contact(inst, "&")
        elif g is Group.PARALLEL:
            em.contact(inst, "|")
        elif g is Group.BLOCK:
            self.blocks -= 1
            em.line(f"a = b{self.blocks} {'&' if base == 'ANB' else '|'} a")
        elif g is Group.STACK:
            if base == "MPS":
                em.line(f"p{self.mps} = a")
                self.mps += 1
            else:
                if base == "MPP":
                    self.mps -= 1
                    em.line(f"a = p{self.mps}")
                else:
                    em.line(f"a = p{self.mps - 1}")
                self.live, self.after_out = True, False
        elif g is Group.MODIFY:
            if base == "INV":
                em.line("a = a ^ 1")
            else:
                k = em.edge()
                rise = f"(e[{k}] ^ 1) & a" if base == "MEP" else f"e[{k}] & (a ^ 1)"
                em.line(f"v = a; a = {rise}; e[{k}] = v")
        elif g is Group.OUTPUT:
            self.after_out = True
            self._output(inst)
        elif g is Group.STL:
            if not self.after_stl:
                self.states = []  # a new state; consecutive STLs merge (all must be ON)
            self.states.append(inst.operands[0].value)
            em.line("sb = " + " and ".join(f"s[{i}]" for i in self.states))
            em.line("a = sb")
            self.live, self.after_out = True, True
        elif g is Group.LABEL:
            self._label(inst)
        elif g is Group.FLOW:
            self._flow(inst)
        self.after_stl = g is Group.STL

    def _output(self, inst: Instruction) -> None:
        em, base = self.em, inst.base
        if base == "CJ":
            if inst.pulse:
                k = em.edge()
                em.line(f"v = a and not e[{k}]; e[{k}] = a; a = v")
            em.open_block("if not a:")
            self.jumps.append(inst.operands[0].value)
            return
        if base == "CALL":
            call = f"_s{inst.operands[0].value}(dt)"
            if inst.pulse:
                k = em.edge()
                em.line(f"if a and not e[{k}]:")
                em.line(call, 1)
                em.line(f"e[{k}] = a")
            else:
                em.guarded([call])
            return
        op = inst.operands[0] if inst.operands else None
        if self.states and base in ("SET", "OUT") and op is not None and op.kind == "S":
            resets = [f"s[{i}] = 0" for i in self.states if i != op.value]
            em.guarded([f"s[{op.value}] = 1", *resets])  # a state transfer
            return
        emit_applied(self.em, inst)

    def _label(self, inst: Instruction) -> None:
        n = inst.operands[0].value
        while self.jumps and self.jumps[-1] == n:
            self.jumps.pop()
            self.em.close_block()
        if self.after_fend and self.sub is None:
            self.sub = n  # a subroutine starts
        self.live = False

    def _flow(self, inst: Instruction) -> None:
        em, base = self.em, inst.base
        self.live = False
        if base == "FOR":
            count = read(inst.operands[0], False)
            em.open_block(f"for _i{em.depth} in range(max(1, {count})):")
        elif base == "NEXT":
            em.close_block()
        elif base == "RET":
            self.states = []
        elif base == "FEND":
            self.after_fend = True
            self.main = self._take()
        elif base == "SRET":
            assert self.sub is not None
            self.subs.append((self.sub, self._take()))
            self.sub = None

    def _take(self) -> list[str]:
        lines = list(self.em.finish())
        self.em.lines.clear()
        return lines


def compile_flow(
    program: Program, tables: tuple[str, ...], fixed: tuple[str, ...]
) -> tuple[str, Emitter]:
    """The generated source for a program with flow instructions, and its Emitter."""
    em = Emitter()
    flow = _Flow(em)
    for inst in program.instructions:
        flow.step(inst)
    main = flow.main if flow.main is not None else em.finish()
    header = "def _make(*, " + ", ".join((*tables, *fixed, "h")) + "):\n"
    binds = "".join(f"    h{i} = h[{i}]\n" for i in range(len(em.helpers)))
    funcs = ""
    for n, body in flow.subs:
        text = "\n".join("        " + ln for ln in body) or "        pass"
        funcs += f"    def _s{n}(dt):\n        a = 0\n{text}\n"
    params = ", ".join(f"{n}={n}" for n in (*tables, *fixed))
    params += "".join(f", h{i}=h{i}" for i in range(len(em.helpers)))
    main_text = "\n".join("        " + ln for ln in main) or "        pass"
    source = (
        header + binds + funcs + f"    def scan(dt, {params}):\n        a = 0\n"
        + main_text + "\n    return scan\n"
    )  # fmt: skip
    return source, em
