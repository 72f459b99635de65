"""A test bench: one cell, its trace, the contract driver, the fault table and `expect`.

`expect(...)` steps virtual time scan by scan until a condition holds and returns the time
(s) it was met; if the window closes first it raises `ExpectationFailed` (an AssertionError)
whose message shows the recent trace of the signals involved:

    bench.expect(alarm="x drive alarm", within_scans=2)
    bench.expect(flag="st_move_done", within_s=3.0)
    bench.expect(flag="st_homed", value=False, stays=True, within_s=1.0)

The bench's own stepping (`step`, `run_for`, `expect`, the `plc` driver's waits) samples the
trace after every scan, as the scenario runner does; a test that calls `cell.step(n)` itself
is still traced, sampled at the END of each scan (the values a Modbus client would read; the
motion signals then lag one scan of field time). Faults scheduled
with a time (`faults.at(0.5, "estop")`) are applied between two scans when the bench's
stepping reaches that time; `faults.apply(...)` applies one now.
"""

from __future__ import annotations

from collections.abc import Iterable

from emulator.cell import Cell
from palletizer.hil.conditions import Condition, condition
from palletizer.hil.faults import FAULTS, FaultError, apply_fault
from palletizer.hil.plc import LockstepPlc
from palletizer.hil.signals import parse_signals
from palletizer.hil.trace import Trace, Value

DEFAULT_SIGNALS = (
    "flags",
    "freq:x",
    "freq:y",
    "freq:z",
    "freq:w",
    "enc:x",
    "enc:y",
    "enc:z",
    "enc:w",
    "drives",
)
RECENT_WINDOW_NS = 500_000_000  # what a failure message shows: the last 0.5 s


class ExpectationFailed(AssertionError):
    """An `expect(...)` whose window closed first; the message carries the recent trace."""


class Faults:
    """The fault table on a bench: `apply(name, axis=None)` now, `at(time_s, name, axis)` later."""

    def __init__(self, bench: Bench) -> None:
        self.bench = bench
        self.pending: list[tuple[int, str, str | None]] = []
        self.applied: list[tuple[float, str, str | None]] = []

    @property
    def names(self) -> list[str]:
        return list(FAULTS)

    def apply(self, name: str, axis: str | None = None) -> None:
        apply_fault(self.bench.cell, name, axis)
        self.applied.append((self.bench.cell.now_ns / 1e9, name, axis))
        self.bench.trace.resample()

    def at(self, time_s: float, name: str, axis: str | None = None) -> None:
        """Apply `name` once virtual time reaches `time_s` (checked before every bench scan)."""
        if name not in FAULTS:
            raise FaultError(f"fault {name!r}: not in the fault table ({', '.join(FAULTS)})")
        self.pending.append((round(time_s * 1e9), name, axis))
        self.pending.sort(key=lambda p: p[0])

    def after(self, delay_s: float, name: str, axis: str | None = None) -> None:
        """Apply `name` `delay_s` from now."""
        self.at(self.bench.cell.now_ns / 1e9 + delay_s, name, axis)

    def due(self) -> None:
        now = self.bench.cell.now_ns
        while self.pending and self.pending[0][0] <= now:
            _, name, axis = self.pending.pop(0)
            self.apply(name, axis)


class Bench:
    """One cell under test; see the module docstring."""

    def __init__(self, cell: Cell, *, signals: Iterable[str] = DEFAULT_SIGNALS) -> None:
        self.cell = cell
        self.trace = Trace(cell, list(signals))
        self.trace.sample()
        self.trace.attach()
        self.plc = LockstepPlc(self)
        self.faults = Faults(self)

    def close(self) -> None:
        self.trace.detach()

    # ---- time ----
    def step(self, scans: int = 1) -> None:
        """Run `scans` scans, applying the scheduled faults between them."""
        cell = self.cell
        for _ in range(scans):
            self.faults.due()
            cell.step(1)
            self.trace.sample()

    def run_for(self, seconds: float) -> None:
        self.step(-(-round(seconds * 1e9) // self.cell.scan_period_ns))

    # ---- expectations ----
    def expect(
        self,
        *,
        within_s: float | None = None,
        within_ms: float | None = None,
        within_scans: int | None = None,
        stays: bool = False,
        **what: Value | str | None,
    ) -> float:
        """Step until the condition (flag=, alarm=, alarm_bit=, signal= with value=, above=,
        below=) holds, at most the window (default: 1 scan); `stays=True`: it must hold at
        every scan of the window. Returns the time (s) met; raises ExpectationFailed."""
        cond = condition(**what)  # type: ignore[arg-type]
        windows = [w for w in (within_s, within_ms, within_scans) if w is not None]
        if len(windows) > 1:
            raise ValueError("expect takes one of within_s, within_ms, within_scans")
        period = self.cell.scan_period_ns
        if within_s is not None:
            scans = -(-round(within_s * 1e9) // period)
        elif within_ms is not None:
            scans = -(-round(within_ms * 1e6) // period)
        else:
            scans = within_scans if within_scans is not None else 1
        self._ensure_traced(cond)
        window = f"within {scans} scan{'s' if scans != 1 else ''}"
        for _ in range(scans):
            self.step(1)
            holds = cond.holds(self._value(cond))
            if stays and not holds:
                raise self._failure(cond, f"{cond.text} broke at {self.cell.now_ns / 1e9:.3f} s")
            if holds and not stays:
                return self.cell.now_ns / 1e9
        if stays:
            return self.cell.now_ns / 1e9
        raise self._failure(
            cond, f"{cond.text} not met {window} (by {self.cell.now_ns / 1e9:.3f} s)"
        )

    def _ensure_traced(self, cond: Condition) -> None:
        if cond.signal not in self.trace.changes:
            (sig,) = parse_signals([cond.signal])
            self.trace.signals.append(sig)
            self.trace.by_name[sig.name] = sig
            self.trace.changes[sig.name] = [(self.cell.now_ns, sig.probe(self.cell))]
            if sig.pulse_train:
                self.trace.bursts[sig.name] = []

    def _value(self, cond: Condition) -> Value | None:
        sig = self.trace.by_name[cond.signal]
        if sig.counter:  # a rate: the trace worked it out at the last END
            series = self.trace.changes[cond.signal]
            return series[-1][1] if series else None
        return sig.probe(self.cell)

    def _failure(self, cond: Condition, headline: str) -> ExpectationFailed:
        involved = [cond.signal] + [
            n for n in ("st_alarm", "alarm_code") if n != cond.signal and n in self.trace.changes
        ]
        now = self._value(cond)
        return ExpectationFailed(
            f"{headline}; {cond.signal} is {now!r}\n"
            + self.trace.recent(involved, window_ns=RECENT_WINDOW_NS)
        )
