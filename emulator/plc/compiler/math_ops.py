"""Code emitters for the arithmetic, logic, block-move, bit and float instructions (FX3U
programming manual, FNC10-FNC35 and the E-instructions; choices in docs/il.md).

Integer instructions are inlined (signed reads, stores that wrap as the PLC); the float
instructions call one `floats.FloatOp` each (single-precision rounding and the float error
rules live there, in one place).
"""

from __future__ import annotations

from array import array

from emulator.plc.compiler.expr import BIT_TABLE, WORD_TABLE, Emitter, read, store
from emulator.plc.il import Instruction
from emulator.plc.instructions import FLOAT_OPS
from emulator.plc.operands import Operand
from emulator.plc.scan import VALUE_ERROR_CODE


def _words(op: Operand, var: str, count: int) -> list[str]:
    """Store `count` 16-bit words of the int in `var` (low word first) from op (D/R)."""
    t, i = WORD_TABLE[op.kind], op.value
    return [f"{t}[{i + k}] = ({var} >> {16 * k}) & 65535" for k in range(count)]


def _error(em: Emitter, inst: Instruction) -> str:
    return em.helper("operr", step=inst.step)


def math_body(em: Emitter, inst: Instruction) -> list[str] | None:
    """The statements of one instruction executed under its drive, or None if not ours."""
    base, w, ops = inst.base, inst.wide, inst.operands
    if base == "MUL":  # 16 x 16 -> 32 bits in D(n+1),D(n); D form: 64 bits in D(n+3)..D(n)
        s1, s2, d = ops
        return [f"v = {read(s1, w)} * {read(s2, w)}", *_words(d, "v", 4 if w else 2)]
    if base == "DIV":  # quotient D(n), remainder D(n+1); D form: pairs D(n), D(n+2)
        s1, s2, d = ops
        err = _error(em, inst)
        t, i = WORD_TABLE[d.kind], d.value
        rem = {"D": "d", "R": "r"}[d.kind]
        rem_store = (
            [f"{rem}[{i + 2}] = r & 65535", f"{rem}[{i + 3}] = (r >> 16) & 65535"]
            if w
            else [f"{t}[{i + 1}] = r & 65535"]
        )
        return [
            f"v = {read(s1, w)}; u = {read(s2, w)}",
            "if u == 0:",
            f"    {err}({VALUE_ERROR_CODE})",  # division by zero: an operation error
            "else:",
            "    q = abs(v) // abs(u)",  # truncated toward zero; remainder has v's sign
            "    if (v < 0) != (u < 0): q = -q",
            "    r = v - q * u",
            *("    " + ln for ln in (*_words(d, "q", 2 if w else 1), *rem_store)),
        ]
    if base in ("WAND", "WOR", "WXOR"):
        s1, s2, d = ops
        sym = {"WAND": "&", "WOR": "|", "WXOR": "^"}[base]
        return [f"v = {read(s1, w)} {sym} {read(s2, w)}", *store(d, "v", w)]
    if base == "NEG":
        d = ops[0]
        return [f"v = -{read(d, w)}", *store(d, "v", w)]  # -(-32768) wraps to -32768
    if base == "ZCP":
        s1, s2, s, d = ops
        t, i = BIT_TABLE[d.kind], d.value
        return [
            f"v = {read(s1, w)}; u = {read(s2, w)}; q = {read(s, w)}",
            "if v > u: u = v",  # s1 > s2: s2 is taken as s1 (R)
            f"{t}[{i}] = q < v; {t}[{i + 1}] = v <= q <= u; {t}[{i + 2}] = q > u",
        ]
    if base == "BMOV":
        s, d, n = ops
        ts, td, c = WORD_TABLE[s.kind], WORD_TABLE[d.kind], n.value
        # a slice copies its source first: overlapping runs move as on the FX3U (no smear)
        return [f"{td}[{d.value}:{d.value + c}] = {ts}[{s.value}:{s.value + c}]"]
    if base == "FMOV":
        s, d, n = ops
        td, c = WORD_TABLE[d.kind], n.value
        arr = em.const(array)
        if w:
            return [
                f"v = {read(s, True)}",
                f"{td}[{d.value}:{d.value + 2 * c}:2] = {arr}('H', [v & 65535]) * {c}",
                f"{td}[{d.value + 1}:{d.value + 2 * c}:2] = {arr}('H', [(v >> 16) & 65535]) * {c}",
            ]
        return [
            f"v = {read(s, False)} & 65535",
            f"{td}[{d.value}:{d.value + c}] = {arr}('H', [v]) * {c}",
        ]
    if base == "ALT":
        return [f"{BIT_TABLE[ops[0].kind]}[{ops[0].value}] ^= 1"]
    if base in ("SFTL", "SFTR"):
        fill, d, n1, n2 = ops
        ts, td = BIT_TABLE[fill.kind], BIT_TABLE[d.kind]
        a, nb, k = d.value, n1.value, n2.value
        src = f"{ts}[{fill.value}:{fill.value + k}]"
        if base == "SFTL":  # toward higher numbers; s fills the lowest k bits
            return [
                f"q = {src}",
                f"{td}[{a + k}:{a + nb}] = {td}[{a}:{a + nb - k}]",
                f"{td}[{a}:{a + k}] = q",
            ]
        return [
            f"q = {src}",
            f"{td}[{a}:{a + nb - k}] = {td}[{a + k}:{a + nb}]",
            f"{td}[{a + nb - k}:{a + nb}] = q",
        ]
    if base == "FLT":
        s, d = ops
        h = em.helper("float", op="FLT", sources=(), dst=(d.kind, d.value), wide=w, step=inst.step)
        return [f"{h}({read(s, w)})"]
    if base == "INT":
        s, d = ops
        h = em.helper(
            "float", op="INT", sources=((s.kind, s.value),), dst=(None, 0), wide=w, step=inst.step
        )
        return [f"v = {h}()", "if v is not None:", *("    " + ln for ln in store(d, "v", w))]
    if base in FLOAT_OPS:
        *srcs, d = ops
        h = em.helper(
            "float",
            op=base,
            sources=tuple((o.kind, o.value) for o in srcs),
            dst=(d.kind, d.value),
            wide=True,
            step=inst.step,
        )
        return [f"{h}()"]
    return None
