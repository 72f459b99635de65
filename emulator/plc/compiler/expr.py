"""Building blocks of the generated scan: the Emitter (lines, contact chains, shared guards)
and the operand expressions, the Python text that reads or stores one IL operand (device
tables are the scan function's locals: x, y, m, s, ts, cs, d, r, tn, cn16, c32; kb/bk are the
KnM packing tables of runtime.py).

Word devices hold unsigned 16-bit values; signed reads are `(w ^ 0x8000) - 0x8000`, 32-bit
pairs are low word first (docs/hardware.md#fx3u-devices, M).
"""

from __future__ import annotations

from typing import Any

from cellspec.devices import C32_FIRST
from emulator.plc.il import Instruction
from emulator.plc.operands import Operand

BIT_TABLE = {"X": "x", "Y": "y", "M": "m", "S": "s", "TS": "ts", "CS": "cs"}
WORD_TABLE = {"D": "d", "R": "r", "TN": "tn"}


class Ix(str):
    """The run-time index of an indexed operand (D100Z0 -> "j0") standing in for its device
    number: `Ix("j0") + 1` is "(j0 + 1)", so every `{i}` / `{i + 1}` in the emitters works."""

    def __add__(self, k: object) -> Ix:
        return Ix(f"({self} + {k})")


def bit(op: Operand) -> str:
    return f"{BIT_TABLE[op.kind]}[{op.value}]"


def _digit_bits(op: Operand) -> str:
    """The bytearray slice of a KnX/KnY/KnM/KnS operand's 4n bits, head first."""
    return f"{BIT_TABLE[op.bit_kind]}[{op.value}:{op.value + op.bit_count}]"


def _digit_value(op: Operand) -> str:
    # head = bit 0: reverse the slice so the head is the last binary digit; `kb` maps each
    # 0/1 byte to b"0"/b"1" (runtime.BITS_TO_DIGITS), so int(..., 2) packs 4n bits at once
    return f"int({_digit_bits(op)}[::-1].translate(kb), 2)"


def read(op: Operand, wide: bool) -> str:
    """Signed value of a source operand (16- or 32-bit)."""
    if op.is_const:
        return repr(op.value)
    if op.is_digits:
        if op.digits == (8 if wide else 4):  # the head + 15 (+ 31) bit is the sign bit
            sign = 2147483648 if wide else 32768
            return f"(({_digit_value(op)} ^ {sign}) - {sign})"
        return _digit_value(op)  # K1-K3 (K1-K7 in 32 bits): the upper bits read as 0 (manual)
    if op.kind == "CN":
        if op.value >= C32_FIRST:
            return f"c32[{op.value - C32_FIRST}]"
        return f"((cn16[{op.value}] ^ 32768) - 32768)"
    t, i = WORD_TABLE[op.kind], op.value
    if wide:
        return f"((({t}[{i}] | ({t}[{i + 1}] << 16)) ^ 2147483648) - 2147483648)"
    return f"(({t}[{i}] ^ 32768) - 32768)"


def read_raw16(op: Operand) -> str:
    """Unsigned 16-bit value (for plain copies, which need no sign)."""
    if op.is_const:
        return repr(op.value & 0xFFFF)
    if op.is_digits:
        return _digit_value(op)  # n <= 4 in a 16-bit operation: already 0..65535
    if op.kind == "CN":
        return f"cn16[{op.value}]"
    return f"{WORD_TABLE[op.kind]}[{op.value}]"


def _read_unsigned(op: Operand, wide: bool) -> str | None:
    """The operand's raw (unsigned) 16/32-bit pattern, where that is a cheap expression."""
    if op.is_const:
        return repr(op.value & (0xFFFFFFFF if wide else 0xFFFF))
    if op.is_digits or op.kind not in WORD_TABLE:
        return None
    t, i = WORD_TABLE[op.kind], op.value
    return f"({t}[{i}] | ({t}[{i + 1}] << 16))" if wide else f"{t}[{i}]"


def compare(s1: Operand, s2: Operand, rel: str, wide: bool) -> str:
    """A comparison contact (LD= LD<> LD< ...) as an expression. Equality holds exactly when
    the raw bit patterns are equal, so = and <> on words and constants compare unsigned
    values and skip the sign conversion; a 32-bit word pair against 0 is one OR."""
    if rel in ("=", "<>"):
        op = "==" if rel == "=" else "!="
        u1, u2 = _read_unsigned(s1, wide), _read_unsigned(s2, wide)
        if u1 is not None and u2 is not None:
            if wide and u2 == "0" and not s1.is_const:
                t, i = WORD_TABLE[s1.kind], s1.value
                u1 = f"({t}[{i}] | {t}[{i + 1}])"  # zero exactly when both words are
            return f"({u1} {op} {u2})"
    else:
        op = rel
    return f"({read(s1, wide)} {op} {read(s2, wide)})"


def store(op: Operand, var: str, wide: bool) -> list[str]:
    """Statements that store the int in `var` (any magnitude) into op, wrapping as the PLC."""
    if op.is_digits:
        # only the low 4n bits reach the bit devices (head = bit 0); `bk` maps b"0"/b"1" to
        # 0/1 bytes (runtime.DIGITS_TO_BITS)
        nb = op.bit_count
        text = f'f"{{{var} & {(1 << nb) - 1}:0{nb}b}}"'
        return [f"{_digit_bits(op)} = {text}[::-1].encode().translate(bk)"]
    if op.kind == "CN":
        if op.value >= C32_FIRST:
            j = op.value - C32_FIRST
            return [f"c32[{j}] = (({var} & 4294967295) ^ 2147483648) - 2147483648"]
        return [f"cn16[{op.value}] = {var} & 65535"]
    t, i = WORD_TABLE[op.kind], op.value
    if wide:
        return [f"{t}[{i}] = {var} & 65535", f"{t}[{i + 1}] = ({var} >> 16) & 65535"]
    return [f"{t}[{i}] = {var} & 65535"]


class Emitter:
    """Collects generated lines, edge-memory slots, helper objects and constants.

    Two things keep the generated scan short (each executed Python bytecode costs ~10 ns, and
    the program runs 1000 times per simulated second):
    - the contacts of a chain are one short-circuit expression (`a = m[10] and not m[21]`),
      stored into `a` only when the next statement needs it: a chain stops at its first open
      contact. Only side-effect-free contacts join a chain (edge contacts update their memory
      every scan, so they are statements);
    - consecutive instructions executed under the same result share one `if a:` block."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.edges = 0
        self.positioning = 0  # positioning instructions: one ScanState.positioning_idle bit each
        self.helpers: list[tuple[str, dict[str, Any]]] = []
        self.constants: list[Any] = []
        self._comments: list[str] = []  # comments of the instructions not yet emitted
        self._acc: str | None = None  # the value of `a`, not yet stored (side-effect free)
        self._acc_op = ""  # the top-level operator of _acc ("and", "or" or "")
        self._guard_open = False  # an `if a:` block is open
        self.depth = 0  # block nesting of the program-flow compiler (flow.py); 0 otherwise
        self._opened: list[int] = []  # where each open block's lines start

    def line(self, text: str, indent: int = 0) -> None:
        """A statement (it may read or set `a`): stores a pending chain, closes a guard."""
        self._store_acc()
        self._guard_open = False
        self._flush_comments(0)
        self.lines.append("    " * (indent + self.depth) + text)

    def guarded(self, body: list[str]) -> None:
        """Statements executed when `a` is ON; joins the `if a:` block open before it."""
        self._store_acc()
        if self._guard_open:
            self._flush_comments(1)
        else:
            self._flush_comments(0)
            self.lines.append("    " * self.depth + "if a:")
            self._guard_open = True
        pad = "    " * (self.depth + 1)
        self.lines.extend(pad + ln for ln in body)

    def finish(self) -> list[str]:
        """The generated lines (the program's end: nothing may be left pending)."""
        self._store_acc()
        self._flush_comments(0)
        return self.lines

    def comment(self, inst: Instruction) -> None:
        ops = " ".join(o.text for o in inst.operands) if inst.spec.roles else ""
        self._comments.append(f"# {inst.line}: {inst.mnemonic} {ops}".rstrip())

    def _flush_comments(self, indent: int) -> None:
        self.lines.extend("    " * (indent + self.depth) + c for c in self._comments)
        self._comments.clear()

    def _store_acc(self) -> None:
        if self._acc is not None:
            self._guard_open = False
            self._flush_comments(0)
            self.lines.append("    " * self.depth + f"a = {self._acc}")
            self._acc, self._acc_op = None, ""

    def edge(self) -> int:
        self.edges += 1
        return self.edges - 1

    def positioning_slot(self) -> int:
        """The next positioning instruction's index into ScanState.positioning_idle."""
        self.positioning += 1
        return self.positioning - 1

    def helper(self, kind: str, **args: Any) -> str:
        self.helpers.append((kind, args))
        return f"h{len(self.helpers) - 1}"

    def const(self, value: Any) -> str:
        self.constants.append(value)
        return f"k[{len(self.constants) - 1}]"

    # ---- contacts ----
    def contact(self, inst: Instruction, how: str) -> None:
        name = inst.base
        lead = "LD" if name.startswith("LD") else "AND" if name.startswith("AN") else "OR"
        rest = name[len(lead) :] if name.startswith(lead) else name[2:]  # ANI -> "I"
        if rest[:1] in ("=", "<", ">"):
            self._combine(how, compare(inst.operands[0], inst.operands[1], rest, inst.wide))
            return
        dev = bit(inst.operands[0])
        if rest == "":
            self._combine(how, dev)
        elif rest == "I":
            self._combine(how, f"(not {dev})")
        else:
            k = self.edge()
            edge = f"v & (e[{k}] ^ 1)" if rest == "P" else f"e[{k}] & (v ^ 1)"
            target = {"=": "a = ", "&": "a = a & ", "|": "a = a | "}[how]
            self.line(f"v = {dev}; {target}{edge}; e[{k}] = v")

    def open_block(self, header: str) -> None:
        """A nested block (`if not a:`, `for ...:`) for the flow compiler (flow.py)."""
        self.line(header)
        self.depth += 1
        self._opened.append(len(self.lines))

    def close_block(self) -> None:
        """End the innermost open_block (a `pass` if nothing but comments is inside)."""
        self._store_acc()
        start = self._opened.pop()
        if all(ln.lstrip().startswith("#") for ln in self.lines[start:]):
            self.lines.append("    " * self.depth + "pass")
        self._guard_open = False
        self.depth -= 1

    def and_bus(self, var: str) -> None:
        """AND the current result with `var` (an STL state's bus, flow.py)."""
        self._combine("&", var)

    def _combine(self, how: str, expr: str) -> None:
        """Extend the pending chain: LD starts it, AND/OR join it with `and`/`or` (their truth
        values are the ladder's; a bit device holds 0 or 1)."""
        if how == "=":
            self._acc, self._acc_op = expr, ""
            return
        op = "and" if how == "&" else "or"
        base = "a" if self._acc is None else self._acc
        if self._acc_op not in ("", op):
            base = f"({base})"
        self._acc, self._acc_op = f"{base} {op} {expr}", op
