"""What a trace can record: signal names, parsed once into probes that read a `Cell`.

A signal name is one of (case as shown; X/Y numbers are octal, as on the FX3U):

- a device: ``X014``, ``Y010``, ``M20``, ``D30`` (one 16-bit word), ``D8340:32`` (a 32-bit value,
  low word first, signed);
- a register-contract name (protocols/contract.py): ``st_homed``, ``cmd_move``, ``alarm_code``,
  ``position_x`` (32-bit entries read as 32 bits);
- per axis (x, y, z, w): ``freq:x`` (pulse frequency on the axis's pulse output, Hz, exact count
  over the scan), ``pulses:x`` (pulse count per scan; the VCD also draws the pulse train),
  ``droop:x`` (command pulses, the drive's monitor), ``enc:x`` (encoder, pulses), ``inp:x``,
  ``alm:x`` (the drive's output terminals as wired: ALM ON = no alarm), ``alarm:x`` (the
  drive's alarm number, 0 = none);
- ``tool`` (the tool point: ``tool_x_mm``, ``tool_y_mm``, ``tool_z_mm``);
- groups: ``axes`` (enc, freq and droop of every axis), ``flags`` (every status bit and
  alarm_code), ``drives`` (inp, alm, alarm of every axis).

A bad name raises `SignalError` naming it and the rule.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from enum import Enum

from cellspec.devices import BIT_KINDS, parse_device
from cellspec.errors import DeviceError, PalletizerError
from emulator.cell import Cell
from emulator.plc.positioning.devices import D_CURRENT, d_block
from protocols import contract

AXES = ("x", "y", "z", "w")


class SignalError(PalletizerError):
    """A signal name a trace cannot record: names it and the rule."""


class Kind(Enum):
    """How a signal's value is typed (and drawn in a VCD)."""

    BIT = "bit"
    INT = "int"
    REAL = "real"


Probe = Callable[[Cell], "bool | int | float"]


@dataclass(frozen=True, slots=True)
class Signal:
    """One recorded signal: its name, type, units and how to read it from a cell.

    `counter` marks a probe that reads a running count (a pulse output's current value): the
    trace records its change per scan (pulses, or Hz when `per_second`)."""

    name: str
    kind: Kind
    units: str
    probe: Probe
    counter: bool = False
    per_second: bool = False

    @property
    def pulse_train(self) -> bool:
        """Drawn as a pulse train in a VCD (a `pulses:` signal)."""
        return self.counter and not self.per_second


def _device(text: str) -> Signal:
    wide = text.endswith(":32")
    name = text[:-3] if wide else text
    try:
        ref = parse_device(name)
    except DeviceError as exc:
        raise SignalError(f"signal {text!r}: {exc}") from None
    kind, index = ref.kind, ref.index
    if kind in BIT_KINDS or kind in ("T", "C"):
        if wide:
            raise SignalError(f"signal {text!r}: ':32' applies to word devices (D, R) only")
        table = "TS" if kind == "T" else "CS" if kind == "C" else kind
        return Signal(text.upper(), Kind.BIT, "", lambda c: bool(c.memory.bit_table(table)[index]))
    if kind in ("D", "R"):  # (parse_device checked the index: read the table directly)
        return _word(text.upper(), "", kind, index, wide)
    if wide:
        return Signal(text.upper(), Kind.INT, "", lambda c: c.memory.get_s32(kind, index))
    return Signal(text.upper(), Kind.INT, "", lambda c: c.memory.get_word(kind, index))


def _word(name: str, units: str, kind: str, index: int, wide: bool) -> Signal:
    """A D or R word (16-bit unsigned), or a 32-bit signed pair, low word first."""
    if wide:

        def s32(c: Cell) -> int:
            table = c.memory.d if kind == "D" else c.memory.r
            value = table[index] | table[index + 1] << 16
            return value - (1 << 32) if value >> 31 else value

        return Signal(name, Kind.INT, units, s32)
    if kind == "D":
        return Signal(name, Kind.INT, units, lambda c: int(c.memory.d[index]))
    return Signal(name, Kind.INT, units, lambda c: int(c.memory.r[index]))


def _contract(name: str) -> Signal:
    entry = contract.BY_NAME[name]
    ref = entry.ref
    kind, index = ref.kind, ref.index
    if kind == "M":
        return Signal(name, Kind.BIT, "", lambda c: bool(c.memory.m[index]))
    return _word(name, entry.units, kind, index, entry.words == 2)


def _output_count(axis: str) -> Callable[[Cell], int]:
    """The running pulse count of the output that drives `axis` (its current value)."""
    if axis == "w":
        return lambda c: c.pg.current_address()  # the FX2N-1PG drives the wrist

    def count(c: Cell) -> int:  # D8340/D8350/D8360 (Y000-Y002), 32-bit, low word first
        d, first = c.memory.d, d_block(c.io.channel(axis)) + D_CURRENT
        value = d[first] | d[first + 1] << 16
        return value - (1 << 32) if value >> 31 else value

    return count


def _axis(kind: str, axis: str) -> Signal:
    name = f"{kind}:{axis}"
    if kind == "freq":
        return Signal(name, Kind.REAL, "Hz", _output_count(axis), counter=True, per_second=True)
    if kind == "pulses":
        return Signal(name, Kind.INT, "pls", _output_count(axis), counter=True)
    if kind == "droop":
        return Signal(name, Kind.INT, "pls", lambda c: c.drives[axis].monitor().droop_pls)
    if kind == "enc":
        return Signal(name, Kind.INT, "enc", lambda c: c.drives[axis].position_enc)
    if kind == "inp":
        return Signal(name, Kind.BIT, "", lambda c: c.drives[axis].inp)
    if kind == "alm":
        return Signal(name, Kind.BIT, "", lambda c: c.drives[axis].alm)
    if kind == "alarm":
        return Signal(name, Kind.INT, "AL", lambda c: c.drives[axis].alarm or 0)
    raise SignalError(
        f"signal {name!r}: unknown per-axis kind {kind!r} (the rule: one of "
        f"{', '.join(AXIS_KINDS)})"
    )


AXIS_KINDS = ("freq", "pulses", "droop", "enc", "inp", "alm", "alarm")
_AXIS_RE = re.compile(r"^([a-z]+):([a-z])$")


def _tool_coordinate(i: int) -> Probe:
    return lambda cell: cell.robot.tool_point_mm()[i]


def _tool() -> list[Signal]:
    return [
        Signal(f"tool_{c}_mm", Kind.REAL, "mm", _tool_coordinate(i)) for i, c in enumerate("xyz")
    ]


GROUPS: dict[str, tuple[str, ...]] = {
    "axes": tuple(f"{k}:{a}" for a in AXES for k in ("enc", "freq", "droop")),
    "flags": (*tuple(e.name for e in contract.STATUS if e.ref.kind == "M"), "alarm_code"),
    "drives": tuple(f"{k}:{a}" for a in AXES for k in ("inp", "alm", "alarm")),
}


def parse_signals(names: Iterable[str]) -> list[Signal]:
    """The signals for `names` (groups expanded, duplicates dropped, order kept)."""
    out: dict[str, Signal] = {}
    for raw in names:
        name = raw.strip()
        if not name:
            continue
        if name in GROUPS:
            for s in parse_signals(GROUPS[name]):
                out.setdefault(s.name, s)
            continue
        signals = _parse_one(name)
        for s in signals:
            out.setdefault(s.name, s)
    if not out:
        raise SignalError("no signals named (e.g. --signals st_homed,freq:x,enc:x,X014)")
    return list(out.values())


def _parse_one(name: str) -> list[Signal]:
    if name == "tool":
        return _tool()
    if name in ("tool_x_mm", "tool_y_mm", "tool_z_mm"):
        return [s for s in _tool() if s.name == name]
    if name in contract.BY_NAME:
        return [_contract(name)]
    m = _AXIS_RE.match(name)
    if m is not None:
        kind, axis = m.groups()
        if axis not in AXES:
            raise SignalError(f"signal {name!r}: axis {axis!r} is not one of x, y, z, w")
        return [_axis(kind, axis)]
    if name[:1].upper() in "XYMSTCDR":
        return [_device(name)]
    raise SignalError(
        f"signal {name!r}: not a device (X014, D30, D8340:32), a contract name (st_homed), "
        f"an axis signal ({', '.join(k + ':x' for k in AXIS_KINDS)}), 'tool' or a group "
        f"({', '.join(GROUPS)})"
    )
