"""A trace's files: VCD (for GTKWave, written with pyvcd), CSV (one row per scan) and a PNG
plot (position and speed per axis against time, other values and bits below, alarms marked).

VCD: timescale 1 ns, one scope `cell`; a signal `freq:x` is the variable `freq_x`. Bits are
1-bit wires, integers 32-bit `integer`s (two's complement), the rest `real`s. A `pulses:`
signal is the pulse count per scan (`pulses_x`) and a 1-bit wire `pulse_train_x` that draws
that many pulses per scan, evenly spaced across it at 50 % duty. The emulator carries a pulse
line per scan as a count (emulator/signals.py), so the count is exact and the edge times
inside a scan are a drawing of it, not a measurement.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from vcd import VCDWriter
from vcd.reader import TokenKind, tokenize

from palletizer.hil.signals import Kind
from palletizer.hil.trace import Trace, Value

INT_BITS = 32
AXES = ("x", "y", "z", "w")


def vcd_name(signal: str) -> str:
    """The VCD variable name of a signal (`freq:x` → `freq_x`)."""
    return signal.replace(":", "_")


def _events(trace: Trace) -> Iterator[tuple[int, int, str, Value]]:
    """Every value change, (time, order, vcd name, value), in time order."""
    out: list[tuple[int, int, str, Value]] = []
    for order, s in enumerate(trace.signals):
        name = vcd_name(s.name)
        out.extend((t, order, name, v) for t, v in trace.changes[s.name])
        if s.pulse_train:
            train = f"pulse_train_{s.name.split(':')[1]}"
            for b in trace.bursts[s.name]:
                span = b.end_ns - b.start_ns
                for k in range(b.pulses):  # k-th pulse: rising at k/n, falling at (k+½)/n
                    rise = b.start_ns + (span * 2 * k) // (2 * b.pulses)
                    fall = b.start_ns + (span * (2 * k + 1)) // (2 * b.pulses)
                    out.append((rise, order, train, True))
                    out.append((fall, order, train, False))
    out.sort(key=lambda e: (e[0], e[1]))
    return iter(out)


def write_vcd(trace: Trace, path: Path | str, *, comment: str = "") -> None:
    """Write the trace as a VCD file (deterministic: no wall-clock date in the header)."""
    with (
        open(path, "w", encoding="ascii") as f,
        VCDWriter(f, timescale="1 ns", date="", comment=comment, version="palletizer trace") as w,
    ):
        variables: dict[str, Any] = {}
        for s in trace.signals:
            name = vcd_name(s.name)
            if s.kind is Kind.BIT:
                variables[name] = w.register_var("cell", name, "wire", size=1, init=0)
            elif s.kind is Kind.INT:
                variables[name] = w.register_var("cell", name, "integer", size=INT_BITS, init=0)
            else:
                variables[name] = w.register_var("cell", name, "real", init=0.0)
            if s.pulse_train:
                train = f"pulse_train_{s.name.split(':')[1]}"
                variables[train] = w.register_var("cell", train, "wire", size=1, init=0)
        for t, _, name, value in _events(trace):
            if isinstance(value, bool):
                w.change(variables[name], t, 1 if value else 0)
            elif isinstance(value, float):
                w.change(variables[name], t, value)
            else:
                w.change(variables[name], t, int(value))
        if trace.times_ns:
            w.flush(trace.end_ns)


def read_vcd(path: Path | str) -> dict[str, list[tuple[int, Value]]]:
    """Read a VCD file back: per variable name, its (time in ns, value) changes, integers as
    signed 32-bit values. Only the VCD files this module writes are promised to parse."""
    names: dict[str, tuple[str, str, int]] = {}
    out: dict[str, list[tuple[int, Value]]] = {}
    scale_ns = 1.0
    now = 0
    with open(path, "rb") as f:
        for tok in tokenize(f):
            kind = tok.kind
            if kind is TokenKind.TIMESCALE:
                ts = tok.timescale
                factor = {"s": 1e9, "ms": 1e6, "us": 1e3, "ns": 1.0, "ps": 1e-3, "fs": 1e-6}
                scale_ns = int(getattr(ts.magnitude, "value", ts.magnitude)) * factor[ts.unit.value]
            elif kind is TokenKind.VAR:
                v = tok.var
                names[v.id_code] = (v.reference, v.type_.value, v.size)
                out[v.reference] = []
            elif kind is TokenKind.CHANGE_TIME:
                now = round(tok.time_change * scale_ns)
            elif kind in (TokenKind.CHANGE_SCALAR, TokenKind.CHANGE_VECTOR, TokenKind.CHANGE_REAL):
                change = tok.data
                ref, type_, size = names[change.id_code]  # type: ignore[union-attr]
                raw = change.value  # type: ignore[union-attr]
                value: Value
                if kind is TokenKind.CHANGE_REAL:
                    value = float(raw)
                elif type_ == "integer":
                    value = int(raw) - (1 << size) if int(raw) >> (size - 1) else int(raw)
                else:
                    value = raw in ("1", 1)
                series = out[ref]
                if series and series[-1][0] == now:
                    series[-1] = (now, value)
                else:
                    series.append((now, value))
    return out


def write_csv(trace: Trace, path: Path | str) -> None:
    """One row per sample (scan): time_s, then every signal (bits as 0/1)."""
    names = [s.name for s in trace.signals]
    with open(path, "w", newline="", encoding="utf-8") as f:
        _csv_rows(trace, names, f)


def _csv_rows(trace: Trace, names: list[str], f: IO[str]) -> None:
    w = csv.writer(f)
    w.writerow(["time_s", *[_header(trace, n) for n in names]])
    for t, values in trace.rows(names):
        w.writerow([f"{t / 1e9:.9f}", *[_cell(v) for v in values]])


def _header(trace: Trace, name: str) -> str:
    units = trace.by_name[name].units
    return f"{name} [{units}]" if units else name


def _cell(value: Value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def plot_png(trace: Trace, path: Path | str, *, title: str = "") -> None:
    """Position (enc:, tool_) and speed (freq:) per axis against time, the other numbers and
    the bits below, spans where an alarm signal is active shaded red on every panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    numeric = [s for s in trace.signals if s.kind is not Kind.BIT]
    bits = [s for s in trace.signals if s.kind is Kind.BIT]
    positions = [s for s in numeric if s.name.startswith(("enc:", "tool_", "position_"))]
    speeds = [s for s in numeric if s.name.startswith("freq:")]
    others = [s for s in numeric if s not in positions and s not in speeds]
    by_units: dict[str, list[Any]] = {}
    for s in positions:  # encoder pulses and millimetres in panels of their own
        by_units.setdefault(s.units, []).append(s)
    panels: list[tuple[str, list[Any]]] = [(f"position ({u})", g) for u, g in by_units.items()]
    if speeds:
        panels.append(("speed (Hz)", speeds))
    panels += [(s.name, [s]) for s in others[:6]]
    if bits:
        panels.append(("bits", bits))
    fig, axes = plt.subplots(
        len(panels), 1, sharex=True, squeeze=False, figsize=(10, 1.2 + 1.8 * len(panels))
    )
    rows = trace.rows()
    times = [t / 1e9 for t, _ in rows]
    index = {s.name: i for i, s in enumerate(trace.signals)}
    spans = _alarm_spans(trace)
    for ax, (label, group) in zip(axes[:, 0], panels, strict=True):
        if label == "bits":
            for k, s in enumerate(group):
                ys = [k * 1.5 + (1.0 if r[index[s.name]] else 0.0) for _, r in rows]
                ax.step(times, ys, where="post", lw=1)
            ax.set_yticks(
                [k * 1.5 + 0.5 for k in range(len(group))], [s.name for s in group], fontsize=7
            )
        else:
            for s in group:
                ax.step(
                    times,
                    [float(r[index[s.name]]) for _, r in rows],
                    where="post",
                    lw=1,
                    label=f"{s.name} [{s.units}]" if s.units else s.name,
                )
            ax.set_ylabel(label, fontsize=8)
            ax.legend(fontsize=7, loc="upper right")
        for a, b in spans:
            ax.axvspan(a, b, color="red", alpha=0.15, lw=0)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("virtual time (s)" + ("; alarms shaded red" if spans else ""))
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _alarm_spans(trace: Trace) -> list[tuple[float, float]]:
    """(start_s, end_s) while st_alarm is on or alarm_code is not 0 (whichever is traced)."""
    name = next((n for n in ("st_alarm", "alarm_code") if n in trace.changes), None)
    if name is None:
        return []
    spans = []
    start: float | None = None
    for t, v in trace.changes[name]:
        if v and start is None:
            start = t / 1e9
        elif not v and start is not None:
            spans.append((start, t / 1e9))
            start = None
    if start is not None:
        spans.append((start, max(trace.end_ns / 1e9, start + 1e-3)))
    return [s for s in spans if not math.isclose(s[0], s[1])]
