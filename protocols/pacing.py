"""Pacing a scanning core against the wall clock, or free-running, in asyncio.

The core knows only virtual time: it runs whole scans when told to (`step`). This runtime
decides when: paced (virtual time = speed × wall time since start, computed from the start
each time so it never drifts; late scans are caught up in batches) or free (as fast as the
machine allows, yielding to the event loop between short batches so Modbus requests are still
served). Modbus requests are applied by the server's END service, which the core calls at the
END of every scan, as the real FX3U does.
"""

from __future__ import annotations

import asyncio
import math
import selectors
import time
from array import array
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Protocol

from emulator.plc.devices import DeviceMemory

MAX_CATCH_UP_SCANS = 1000  # R (ours): scans per batch before yielding to serve I/O
FREE_SLICE_NS = 200_000  # free-running: ~0.2 ms of scanning between yields to the event loop


class Scannable(Protocol):
    """What a runtime and the Modbus server need of a scanning core (the FX3U cell)."""

    @property
    def memory(self) -> DeviceMemory: ...

    @property
    def scan_period_ns(self) -> int: ...

    @property
    def running(self) -> bool: ...

    @property
    def end_services(self) -> list[Callable[[], None]]: ...

    def step(self, scans: int) -> object:
        """Run `scans` scans; each scan calls every `end_services` entry at its END."""


@dataclass(slots=True)
class CountingCore:
    """The smallest honest core: each scan writes the scan count into D registers.

    The scan count (low word) goes to D`first`..D`first+copies-1`, so a read of those
    registers shows whether it saw one scan or a mix of two; the whole 32-bit count follows
    in the next two registers (low word first). Used by the tests, the benchmark and the
    standalone server until the real cell is plugged in.
    """

    scan_period_ns: int = 1_000_000
    memory: DeviceMemory = field(default_factory=DeviceMemory)
    running: bool = True
    end_services: list[Callable[[], None]] = field(default_factory=list)
    scans: int = 0
    first: int = 1000  # D1000 up: clear of the registers the conformance suite writes
    copies: int = 10

    def step(self, scans: int) -> None:
        d = self.memory.d
        for _ in range(scans):
            self.scans += 1
            value = self.scans & 0xFFFF
            end = self.first + self.copies
            for i in range(self.first, end):
                d[i] = value
            d[end] = value
            d[end + 1] = (self.scans >> 16) & 0xFFFF
            for service in self.end_services:
                service()


@dataclass(slots=True)
class RuntimeStats:
    """What the runtime did: batches run and how late the worst wake-up was."""

    scans: int = 0
    batches: int = 0
    max_late_ns: int = 0


class CellRuntime:
    """Runs a core paced (speed × wall time) or free-running (speed None) until cancelled."""

    def __init__(
        self,
        core: Scannable,
        *,
        speed: float | None = 1.0,
        clock_ns: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        if speed is not None and not 0 < speed < math.inf:
            raise ValueError(f"CellRuntime speed must be > 0 or None (free-running), got {speed}")
        if speed is not None and speed_ratio(speed) == 0:
            raise ValueError(f"CellRuntime speed {speed:g} is below 1e-6 (pacing resolution)")
        self.core = core
        self.speed = speed
        self.clock_ns = clock_ns
        self.stats = RuntimeStats()

    async def run(self) -> None:
        """Scan until cancelled."""
        if self.speed is None:
            await self._run_free()
        else:
            await self._run_paced(self.speed)

    async def _run_paced(self, speed: float) -> None:
        period_ns = self.core.scan_period_ns
        ratio = speed_ratio(speed)
        t0_ns = self.clock_ns()
        done = 0
        while True:
            now_ns = self.clock_ns()
            due = scans_due(now_ns - t0_ns, ratio, period_ns) - done
            if due > 0:
                late_ns = now_ns - t0_ns - wall_ns_of_scan(done + 1, ratio, period_ns)
                self.stats.max_late_ns = max(self.stats.max_late_ns, late_ns)
                batch = min(due, MAX_CATCH_UP_SCANS)
                self._step(batch)
                done += batch
                if batch < due:
                    await asyncio.sleep(0)  # still late: serve I/O, then catch up
                    continue
            next_ns = t0_ns + wall_ns_of_scan(done + 1, ratio, period_ns)
            await asyncio.sleep(max(0, next_ns - self.clock_ns()) / 1e9)

    async def _run_free(self) -> None:
        batch = 1
        while True:
            t_ns = self.clock_ns()
            self._step(batch)
            took_ns = self.clock_ns() - t_ns
            if took_ns < FREE_SLICE_NS // 2 and batch < MAX_CATCH_UP_SCANS:
                batch *= 2
            elif took_ns > 2 * FREE_SLICE_NS and batch > 1:
                batch //= 2
            await asyncio.sleep(0)  # one loop iteration: read sockets, send replies

    def _step(self, scans: int) -> None:
        self.core.step(scans)
        self.stats.scans += scans
        self.stats.batches += 1


def speed_ratio(speed: float) -> Fraction:
    """The speed factor as the exact fraction pacing uses (denominator ≤ 10^6)."""
    return Fraction(speed).limit_denominator(1_000_000)


def scans_due(elapsed_ns: int, speed: Fraction, period_ns: int) -> int:
    """Scans whose END has passed after `elapsed_ns` of wall time at `speed` (exact)."""
    return (elapsed_ns * speed.numerator) // (speed.denominator * period_ns)


def wall_ns_of_scan(scan: int, speed: Fraction, period_ns: int) -> int:
    """Wall time after start (ns, rounded up) at which scan number `scan` is due."""
    return -((-scan * period_ns * speed.denominator) // speed.numerator)


async def run_paced_scans(
    step: Callable[[], Awaitable[object]],
    speed: float,
    period_ns: int,
    lateness_ns: array[int],
    *,
    clock_ns: Callable[[], int] = time.monotonic_ns,
) -> None:
    """Await `step()` (one scan) whenever a scan is due at speed × wall time, until cancelled,
    recording how late each started (wall ns) in `lateness_ns`: the field link's PLC service
    paces this way (one scan, one exchange), and benchmarks/bench_fieldlink.py paces the
    in-process cell the same way for its baseline."""
    ratio = Fraction(speed).limit_denominator(1_000_000)
    t0 = clock_ns()
    done = 0
    while True:
        now = clock_ns()
        due = scans_due(now - t0, ratio, period_ns) - done
        for _ in range(min(due, MAX_CATCH_UP_SCANS)):
            lateness_ns.append(clock_ns() - t0 - wall_ns_of_scan(done + 1, ratio, period_ns))
            await step()
            done += 1
        next_ns = t0 + wall_ns_of_scan(done + 1, ratio, period_ns)
        await asyncio.sleep(max(0, next_ns - clock_ns()) / 1e9)


def precise_event_loop() -> asyncio.AbstractEventLoop:
    """An event loop whose timers wake within tens of µs, not 1 ms.

    The default epoll selector rounds timeouts up to whole milliseconds, so a 1 ms scan
    paced on it wakes up to 1 ms late and scans bunch into pairs. select() takes µs timeouts;
    its 1024-descriptor limit is far above the server's connection limit.
    """
    return asyncio.SelectorEventLoop(selectors.SelectSelector())
