"""Code emitters: one small function per instruction family, each producing Python lines.

Semantics follow the FX3U programming manual (basic and applied instructions); the choices
where it is silent or where the emulator simplifies are listed in docs/il.md. Timers count
from the virtual time step `dt` (ns) passed to the scan function, with the sub-resolution
remainder carried per timer in `tf`, so they are exact at their resolution with no drift.
"""

from __future__ import annotations

from array import array
from collections.abc import Mapping
from dataclasses import replace
from typing import Any, cast

from cellspec.devices import C32_FIRST, DeviceRef
from emulator.plc.compiler.expr import (
    BIT_TABLE,
    WORD_TABLE,
    Emitter,
    Ix,
    bit,
    read,
    read_raw16,
    store,
)
from emulator.plc.compiler.math_ops import math_body
from emulator.plc.devices import DeviceMemory
from emulator.plc.floats import make_float_op
from emulator.plc.il import Instruction
from emulator.plc.instructions import POSITIONING
from emulator.plc.operands import Operand
from emulator.plc.ports import PositioningPort, SpecialUnit
from emulator.plc.scan import (
    M_ABNORMAL,
    M_COMPLETE,
    VALUE_ERROR_CODE,
    OperationError,
    PositioningCall,
    ScanState,
    UnitTransfer,
)

MS_NS = 1_000_000
M_ZERO, M_BORROW, M_CARRY = 8020, 8021, 8022  # arithmetic flags (FX3U manual, ADD/SUB)
M_C32_DOWN_BASE = 8000  # M8200+n-200 selects down-counting for C200+n (so M8000 + index)


def timer_resolution_ns(index: int) -> int:
    """docs/hardware.md#fx3u-devices timer table (S): T0-T199 100 ms, T200-T245 10 ms, T246-T249 1
    ms retentive, T250-T255 100 ms retentive, T256-T511 1 ms."""
    if index < 200:
        return 100 * MS_NS
    if index < 246:
        return 10 * MS_NS
    if index < 250:
        return 1 * MS_NS
    if index < 256:
        return 100 * MS_NS
    return 1 * MS_NS


def timer_retentive(index: int) -> bool:
    return 246 <= index <= 255


# ---- outputs and applied instructions ----------------------------------------------------------
def emit_applied(em: Emitter, inst: Instruction) -> None:
    base = inst.base
    if base == "OUT":
        _emit_out(em, inst)
        return
    if base in ("SET", "RST"):
        _emit_set_rst(em, inst)
        return
    if base in ("PLS", "PLF"):
        k = em.edge()
        pulse = f"a & (e[{k}] ^ 1)" if base == "PLS" else f"e[{k}] & (a ^ 1)"
        em.line(f"{bit(inst.operands[0])} = {pulse}; e[{k}] = a")
        return
    if base in POSITIONING:
        _emit_positioning(em, inst)
        return
    if any(o.index_reg for o in inst.operands):
        body = _indexed_body(em, inst)
    else:
        body = _applied_body(em, inst)
    if inst.pulse:
        k = em.edge()
        em.line(f"if a and not e[{k}]:")
        for ln in body:
            em.line(ln, 1)
        em.line(f"e[{k}] = a")
    else:
        em.guarded(body)


def _indexed_body(em: Emitter, inst: Instruction) -> list[str]:
    """An instruction with indexed operands (D100Z0): each index is computed first
    (j0 = 100 + Z0, signed) and checked so that every word the operand covers exists in its
    block (D0-D7999, D8000-D8511 or R); outside, the instruction is an operation error (6706,
    R) and nothing is written. Then the normal body runs with j0 for the device number."""
    base, w = inst.base, inst.wide
    lines: list[str] = []
    checks: list[str] = []
    ops: list[Operand] = []
    for k, op in enumerate(inst.operands):
        if not op.index_reg:
            ops.append(op)
            continue
        words = 2 if w else 1
        if base in ("MUL", "DIV") and op is inst.operands[2]:
            words = 4 if w else 2
        elif base in ("BMOV", "FMOV") and k < 2:
            words = inst.operands[2].value * (2 if w and base == "FMOV" else 1)
        if op.kind == "R":
            lo, hi = 0, 32768
        elif op.value < 8000:
            lo, hi = 0, 8000
        else:
            lo, hi = 8000, 8512
        r = op.index_reg
        lines.append(f"j{k} = {op.value} + ((d[{r}] ^ 32768) - 32768)")
        checks.append(f"{lo} <= j{k} <= {hi - words}")
        ops.append(replace(op, value=cast(int, Ix(f"j{k}")), index_reg=0))
    body = _applied_body(em, replace(inst, operands=tuple(ops)))
    err = em.helper("operr", step=inst.step)
    return [
        *lines,
        f"if {' and '.join(checks)}:",
        *("    " + ln for ln in body),
        "else:",
        f"    {err}({VALUE_ERROR_CODE})",
    ]


def _emit_out(em: Emitter, inst: Instruction) -> None:
    target = inst.operands[0]
    if target.kind == "TS":
        _emit_timer(em, target.value, inst.operands[1])
    elif target.kind == "CS":
        _emit_counter(em, target.value, inst.operands[1])
    else:
        em.line(f"{bit(target)} = a")


def _preset(em: Emitter, op: Operand, wide: bool) -> str:
    if op.is_const:
        return repr(op.value)
    em.line(f"pv = {read(op, wide)}")
    if not wide:
        em.line("if pv < 0: pv = 0")  # a negative 16-bit preset acts as 0 (choice, docs/il.md)
    return "pv"


def _emit_timer(em: Emitter, i: int, preset: Operand) -> None:
    res = timer_resolution_ns(i)
    pv = _preset(em, preset, False)
    em.line("if a:")
    em.line(f"if tr[{i}]:", 1)
    em.line(f"t = tf[{i}] + dt", 2)
    em.line(f"if t >= {res}:", 2)
    em.line(f"q = tn[{i}] + t // {res}", 3)
    em.line(f"t = t % {res}", 3)
    em.line(f"if q >= {pv}: q = {pv}; t = 0", 3)  # the current value stops at the preset
    em.line(f"tn[{i}] = q", 3)
    em.line(f"tf[{i}] = t", 2)
    em.line("else:", 1)
    em.line(f"tr[{i}] = 1", 2)  # timing starts at this execution
    em.line(f"ts[{i}] = tn[{i}] >= {pv}", 1)
    em.line("else:")
    em.line(f"tr[{i}] = 0", 1)
    if not timer_retentive(i):
        em.line(f"tn[{i}] = 0; tf[{i}] = 0; ts[{i}] = 0", 1)


def _emit_counter(em: Emitter, i: int, preset: Operand) -> None:
    wide = i >= C32_FIRST
    pv = _preset(em, preset, wide)
    k = em.edge()
    em.line(f"if a and not e[{k}]:")  # counts the coil's rising edges
    if wide:
        j = i - C32_FIRST
        em.line(f"q = c32[{j}] - 1 if m[{M_C32_DOWN_BASE + i}] else c32[{j}] + 1", 1)
        em.line("if q > 2147483647: q = -2147483648", 1)  # ring counter (FX3U, C200-C255)
        em.line("elif q < -2147483648: q = 2147483647", 1)
        em.line(f"c32[{j}] = q", 1)
    else:
        em.line(f"q = cn16[{i}]", 1)
        em.line(f"if q < {pv}: q = q + 1; cn16[{i}] = q", 1)  # 16-bit stops at the preset
    em.line(f"cs[{i}] = q >= {pv}", 1)
    em.line(f"e[{k}] = a")


def _emit_set_rst(em: Emitter, inst: Instruction) -> None:
    op = inst.operands[0]
    if inst.base == "SET":
        em.guarded([f"{bit(op)} = 1"])
        return
    i = op.value
    if op.kind == "TS":
        em.guarded([f"ts[{i}] = 0; tn[{i}] = 0; tf[{i}] = 0"])
    elif op.kind == "CS":
        cur = f"c32[{i - C32_FIRST}]" if i >= C32_FIRST else f"cn16[{i}]"
        em.guarded([f"cs[{i}] = 0; {cur} = 0"])
    elif op.kind in WORD_TABLE:
        em.guarded([f"{WORD_TABLE[op.kind]}[{i}] = 0"])
    else:
        em.guarded([f"{bit(op)} = 0"])


def _applied_body(em: Emitter, inst: Instruction) -> list[str]:
    base, w, ops = inst.base, inst.wide, inst.operands
    if base == "MOV":
        src, dst = ops
        if not w:
            if dst.is_digits:
                return [f"v = {read_raw16(src)}", *store(dst, "v", False)]
            return [f"{read_raw16(dst)} = {read_raw16(src)}"]
        if src.kind in ("D", "R") and dst.kind in ("D", "R"):
            ts_, td = WORD_TABLE[src.kind], WORD_TABLE[dst.kind]
            return [  # tuple assignment: overlapping pairs (DMOV D0 D1) copy correctly
                f"{td}[{dst.value}], {td}[{dst.value + 1}] = "
                f"{ts_}[{src.value}], {ts_}[{src.value + 1}]"
            ]
        return [f"v = {read(src, True)}", *store(dst, "v", True)]
    if base == "CMP":
        s1, s2, d = ops
        t, i = BIT_TABLE[d.kind], d.value
        return [
            f"v = {read(s1, w)}; u = {read(s2, w)}",
            f"{t}[{i}] = v > u; {t}[{i + 1}] = v == u; {t}[{i + 2}] = v < u",
        ]
    if base in ("ADD", "SUB"):
        s1, s2, d = ops
        sign = "+" if base == "ADD" else "-"
        hi, lo = (2147483647, -2147483648) if w else (32767, -32768)
        mask = 4294967295 if w else 65535
        return [
            f"v = {read(s1, w)} {sign} {read(s2, w)}",
            f"m[{M_CARRY}] = v > {hi}; m[{M_BORROW}] = v < {lo}; m[{M_ZERO}] = v & {mask} == 0",
            *store(d, "v", w),
        ]
    if base in ("INC", "DEC"):
        d = ops[0]
        step = "+ 1" if base == "INC" else "- 1"
        if not w and not d.is_digits:  # unsigned wrap == signed: 32767 + 1 -> -32768 (INC)
            return [f"{read_raw16(d)} = ({read_raw16(d)} {step}) & 65535"]
        return [f"v = {read(d, True)} {step}", *store(d, "v", True)]
    if base == "ZRST":
        return _zrst(em, ops[0], ops[1])
    if base in ("FROM", "TO"):
        return _unit_transfer(em, inst)
    body = math_body(em, inst)
    if body is not None:
        return body
    raise AssertionError(f"no emitter for {base}")  # pragma: no cover - table guard


def _zrst(em: Emitter, a: Operand, b: Operand) -> list[str]:
    lo, hi = a.value, b.value + 1
    n = hi - lo
    zb = em.const(bytes(n))
    if a.kind == "TS":
        zw = em.const(array("H", bytes(2 * n)))
        zl = em.const([0] * n)
        return [f"ts[{lo}:{hi}] = {zb}; tn[{lo}:{hi}] = {zw}; tf[{lo}:{hi}] = {zl}"]
    if a.kind == "CS":
        if lo >= C32_FIRST:
            zl = em.const([0] * n)
            return [f"cs[{lo}:{hi}] = {zb}; c32[{lo - C32_FIRST}:{hi - C32_FIRST}] = {zl}"]
        zw = em.const(array("H", bytes(2 * n)))
        return [f"cs[{lo}:{hi}] = {zb}; cn16[{lo}:{hi}] = {zw}"]
    if a.kind in WORD_TABLE:
        zw = em.const(array("H", bytes(2 * n)))
        return [f"{WORD_TABLE[a.kind]}[{lo}:{hi}] = {zw}"]
    return [f"{BIT_TABLE[a.kind]}[{lo}:{hi}] = {zb}"]


def _unit_transfer(em: Emitter, inst: Instruction) -> list[str]:
    unit, bfm, dev, count = inst.operands
    read_dir = inst.base == "FROM"
    if dev.is_digits:
        table: str | None = BIT_TABLE[dev.bit_kind]
    else:
        table = None if dev.is_const else WORD_TABLE[dev.kind]
    name = em.helper(
        "unit",
        unit=unit.value,
        read=read_dir,
        table=table,
        first=dev.value,
        count=count.value,
        wide=inst.wide,
        digits=dev.digits,
        step=inst.step,
    )
    bfm_expr = read(bfm, False)
    if dev.is_const:
        return [f"{name}({bfm_expr}, {dev.value})"]
    return [f"{name}({bfm_expr})"]


def _emit_positioning(em: Emitter, inst: Instruction) -> None:
    base, ops, w = inst.base, inst.operands, inst.wide
    out = 2 if base in ("PLSY", "DRVI", "DRVA", "DSZR") else 1
    direction = ops[out + 1] if base != "PLSY" else None
    dog = DeviceRef(ops[0].kind, ops[0].value) if base == "DSZR" else None
    zero = DeviceRef(ops[1].kind, ops[1].value) if base == "DSZR" else None
    slot = em.positioning_slot()
    name = em.helper(
        "pos",
        key=inst.index,
        slot=slot,
        name=inst.mnemonic,
        channel=ops[out].value,
        dir_kind=direction.kind if direction is not None else None,
        dir_index=direction.value if direction is not None else 0,
        dog=dog,
        zero=zero,
        step=inst.step,
    )
    if base == "PLSY":
        call = f"{name}(a, {read(ops[0], w)}, {read(ops[1], w)})"
    elif base in ("DRVI", "DRVA"):
        call = f"{name}(a, {read(ops[1], w)}, {read(ops[0], w)})"
    elif base == "PLSV":
        call = f"{name}(a, {read(ops[0], w)})"
    else:
        call = f"{name}(a)"
    # The idle skip (the PositioningPort rule): an instruction not energized now nor at its
    # last call (its bit in `pi`, ScanState.positioning_idle, set by PositioningCall) writes
    # the port's "nothing" result without a call
    em.line(f"if a or not pi[{slot}]:")
    em.line(call, 1)
    em.line("else:")
    em.line(f"m[{M_COMPLETE}] = 0; m[{M_ABNORMAL}] = 0", 1)


def make_helper(
    kind: str,
    args: dict[str, Any],
    mem: DeviceMemory,
    state: ScanState,
    positioning: PositioningPort | None,
    units: Mapping[int, SpecialUnit],
) -> object:
    error = OperationError(mem, args["step"])
    if kind == "operr":
        return error
    if kind == "float":
        return make_float_op(args, mem, error)
    if kind == "unit":
        table = getattr(mem, args["table"]) if args["table"] is not None else None
        return UnitTransfer(
            units=units,
            unit=args["unit"],
            read=args["read"],
            table=table,
            first=args["first"],
            count=args["count"],
            wide=args["wide"],
            digits=args["digits"],
            error=error,
        )
    dir_kind = args["dir_kind"]
    return PositioningCall(
        port=positioning,
        key=args["key"],
        name=args["name"],
        channel=args["channel"],
        mem=mem,
        dir_table=mem.bit_table(dir_kind) if dir_kind is not None else None,
        dir_index=args["dir_index"],
        dog=args["dog"],
        zero=args["zero"],
        error=error,
        idle=state.positioning_idle,
        slot=args["slot"],
    )
