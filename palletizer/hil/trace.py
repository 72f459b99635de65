"""A trace: chosen signals of a `Cell`, sampled once per scan, stored as value changes on the
cell's virtual clock (integer ns). Pure: it reads the cell and keeps lists; the files (VCD,
CSV, PNG) are written by `palletizer.hil.trace_files`.

Two ways to sample: call `sample()` after each `cell.step(1)` (what the scenario runner and
the pytest plugin do: the value at `cell.now_ns`, after the field moved), or `attach()` it
as an END service, for a cell that something else steps (a served cell: sampled at the END
of every scan, as a Modbus client would see it). While the power is off no scan runs; a
sampler that calls `sample()` still records the dark cell.

Counters (`freq:`, `pulses:`) are recorded as the change of the output's current value since
the previous sample: the exact pulse count of the interval (and, for `freq:`, that count over
the interval's length); a change too large to be pulses at 100 kHz is the program rewriting the
current value (the end of a DSZR, a power cut) and counts as none. A `pulses:` signal also
keeps every non-empty interval so a VCD can draw the pulse train inside the scan (see
`trace_files.write_vcd`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from emulator.cell import Cell
from emulator.plc.positioning.devices import MAX_FREQ_HZ
from emulator.pulse_unit.bfm import MAX_SPEED_HZ as PG_MAX_SPEED_HZ
from palletizer.hil.signals import Kind, Signal, SignalError, parse_signals

Value = bool | int | float
# FX3U Y000-Y002 and FX2N-1PG both top out at 100 kHz (the hardware facts, S): a larger change of a
# current value in one interval is a preset by the program, not pulses.
MAX_OUTPUT_HZ = max(MAX_FREQ_HZ, PG_MAX_SPEED_HZ)


def _max_pulses(dt_ns: int) -> int:
    return -(-MAX_OUTPUT_HZ * dt_ns // 1_000_000_000) + 1


@dataclass(frozen=True, slots=True)
class PulseBurst:
    """`pulses` whole pulses on one output between `start_ns` and `end_ns` (one scan)."""

    start_ns: int
    end_ns: int
    pulses: int


class Trace:
    """The recorder and its recording. `signals` are names (see `signals.parse_signals`) or
    parsed `Signal`s."""

    def __init__(self, cell: Cell, signals: Iterable[str | Signal]) -> None:
        names = [s for s in signals if isinstance(s, str)]
        parsed = [s for s in signals if isinstance(s, Signal)]
        self.cell = cell
        self.signals: list[Signal] = parsed + (parse_signals(names) if names else [])
        if not self.signals:
            raise SignalError("a trace needs at least one signal")
        self.by_name = {s.name: s for s in self.signals}
        self.times_ns: list[int] = []
        self.changes: dict[str, list[tuple[int, Value]]] = {s.name: [] for s in self.signals}
        self.bursts: dict[str, list[PulseBurst]] = {
            s.name: [] for s in self.signals if s.pulse_train
        }
        self._counts: dict[str, int] = {}
        self._attached = False

    # ---- recording ----
    def sample(self) -> None:
        """Record every signal at the cell's current time (a repeated time is ignored)."""
        cell = self.cell
        now = cell.now_ns
        times = self.times_ns
        if times and times[-1] >= now:
            return
        last_t = times[-1] if times else None
        times.append(now)
        for s in self.signals:
            value = s.probe(cell)
            if s.counter:
                count = int(value)
                previous = self._counts.get(s.name)
                self._counts[s.name] = count
                delta = 0 if previous is None or last_t is None else abs(count - previous)
                if delta > _max_pulses(now - (last_t or now)):
                    delta = 0  # the PLC rewrote the current value (DSZR end, power cut)
                if s.per_second:
                    value = 0.0 if last_t is None else delta * 1e9 / (now - last_t)
                else:
                    value = delta
                    if delta and last_t is not None:
                        self.bursts[s.name].append(PulseBurst(last_t, now, delta))
            series = self.changes[s.name]
            if not series or series[-1][1] != value:
                series.append((now, value))

    def resample(self) -> None:
        """Record again at the current time, after something wrote the cell between two scans
        (a command bit the program clears at its next scan still shows, for one scan).
        Counters keep their value for this interval."""
        if not self.times_ns or self.times_ns[-1] != self.cell.now_ns:
            self.sample()
            return
        now = self.cell.now_ns
        for s in self.signals:
            if s.counter:
                continue
            value = s.probe(self.cell)
            series = self.changes[s.name]
            if series and series[-1][0] == now:
                series.pop()
            if not series or series[-1][1] != value:
                series.append((now, value))

    def attach(self) -> None:
        """Sample at the END of every scan the cell runs, whoever steps it."""
        if not self._attached:
            self.cell.end_services.append(self.sample)
            self._attached = True

    def detach(self) -> None:
        if self._attached:
            self.cell.end_services.remove(self.sample)
            self._attached = False

    def step(self, scans: int = 1) -> None:
        """Step the cell `scans` scans, sampling after each."""
        cell = self.cell
        if not self.times_ns:
            self.sample()
        for _ in range(scans):
            cell.step(1)
            self.sample()

    # ---- reading ----
    @property
    def start_ns(self) -> int:
        return self.times_ns[0] if self.times_ns else 0

    @property
    def end_ns(self) -> int:
        return self.times_ns[-1] if self.times_ns else 0

    def value_at(self, name: str, time_ns: int) -> Value | None:
        """The value `name` had at `time_ns` (None before its first sample)."""
        value: Value | None = None
        for t, v in self.changes[self._known(name)]:
            if t > time_ns:
                break
            value = v
        return value

    def rows(self, names: Sequence[str] | None = None) -> list[tuple[int, list[Value]]]:
        """One row per sample time: (time_ns, the values of `names`, default all)."""
        chosen = [self._known(n) for n in names or [s.name for s in self.signals]]
        cursors = [0] * len(chosen)
        current: list[Value] = [0] * len(chosen)
        out = []
        for t in self.times_ns:
            for i, n in enumerate(chosen):
                series = self.changes[n]
                while cursors[i] < len(series) and series[cursors[i]][0] <= t:
                    current[i] = series[cursors[i]][1]
                    cursors[i] += 1
            out.append((t, list(current)))
        return out

    def recent(self, names: Iterable[str], *, window_ns: int, limit: int = 12) -> str:
        """The last changes of `names` in the `window_ns` before the trace's end, as text: what
        a failure message shows."""
        end = self.end_ns
        lines = []
        for name in names:
            if name not in self.changes:
                continue
            series = self.changes[name]
            older = [(t, v) for t, v in series if t < end - window_ns]
            shown = [(t, v) for t, v in series if t >= end - window_ns][-limit:]
            head = f"{_fmt(older[-1][1])} " if older else ""
            steps = " ".join(f"{_fmt(v)}@{t / 1e9:.3f}s" for t, v in shown)
            lines.append(f"  {name:>14}: {head}{steps or '(no change)'}")
        return (
            f"trace of the last {window_ns / 1e9:g} s (to {end / 1e9:.3f} s; value@time):\n"
            + "\n".join(lines)
        )

    def _known(self, name: str) -> str:
        if name not in self.changes:
            raise SignalError(f"signal {name!r} is not in this trace ({', '.join(self.changes)})")
        return name

    def kind(self, name: str) -> Kind:
        return self.by_name[self._known(name)].kind


def _fmt(value: Value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)
