"""Pacing arithmetic (exact, no drift) and the runtime loop driven by a test clock."""

from __future__ import annotations

import asyncio
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocols.pacing import (
    MAX_CATCH_UP_SCANS,
    CellRuntime,
    CountingCore,
    scans_due,
    wall_ns_of_scan,
)


class ManualClock:
    def __init__(self) -> None:
        self.now_ns = 0

    def __call__(self) -> int:
        return self.now_ns


async def until(condition: object, runtime_task: asyncio.Task[None]) -> None:
    for _ in range(5000):
        if condition():  # type: ignore[operator]
            return
        if runtime_task.done():
            runtime_task.result()
        await asyncio.sleep(0.0005)
    raise AssertionError("runtime did not get there")


def test_no_drift_over_a_long_run() -> None:
    # 1e9 periods of 1 ms (11.6 days) at 3x: exactly 3e9 scans, by hand.
    assert scans_due(10**9 * 10**6, Fraction(3), 10**6) == 3 * 10**9
    assert scans_due(10**9 * 10**6 - 1, Fraction(3), 10**6) == 3 * 10**9 - 1


@given(
    scan=st.integers(1, 10**9),
    num=st.integers(1, 1000),
    den=st.integers(1, 1000),
    period_ns=st.integers(1000, 10**8),
)
def test_scan_due_exactly_at_its_wall_time(scan: int, num: int, den: int, period_ns: int) -> None:
    speed = Fraction(num, den)
    at_ns = wall_ns_of_scan(scan, speed, period_ns)
    # Independent statement: scan n ENDs at the first wall ns where ns·speed ≥ n·period.
    assert at_ns * speed >= scan * period_ns > (at_ns - 1) * speed
    assert scans_due(at_ns, speed, period_ns) >= scan > scans_due(at_ns - 1, speed, period_ns)


@pytest.mark.parametrize(
    ("speed", "elapsed_ms", "expected"), [(1.0, 10.5, 10), (2.0, 10.5, 21), (0.5, 10.5, 5)]
)
async def test_paced_scans_follow_the_clock(speed: float, elapsed_ms: float, expected: int) -> None:
    clock = ManualClock()
    core = CountingCore(scan_period_ns=1_000_000)
    task = asyncio.create_task(CellRuntime(core, speed=speed, clock_ns=clock).run())
    await asyncio.sleep(0)
    clock.now_ns = round(elapsed_ms * 1e6)
    await until(lambda: core.scans == expected, task)
    for _ in range(20):
        await asyncio.sleep(0.0005)
    assert core.scans == expected  # and not one more while the clock stands still
    task.cancel()


async def test_late_runtime_catches_up_in_batches() -> None:
    clock = ManualClock()
    core = CountingCore(scan_period_ns=1_000_000)
    runtime = CellRuntime(core, speed=1.0, clock_ns=clock)
    task = asyncio.create_task(runtime.run())
    await asyncio.sleep(0)
    clock.now_ns = 2500 * 1_000_000 + 1
    await until(lambda: core.scans == 2500, task)
    # 2500 scans late with batches of at most MAX_CATCH_UP_SCANS (1000): 1000 + 1000 + 500.
    assert MAX_CATCH_UP_SCANS == 1000
    assert runtime.stats.batches == 3
    assert runtime.stats.max_late_ns == 2499 * 1_000_000 + 1
    task.cancel()


async def test_free_running_still_lets_requests_through() -> None:
    core = CountingCore(first=1000)
    served: list[int] = []
    core.end_services.append(lambda: served.append(core.scans))
    task = asyncio.create_task(CellRuntime(core, speed=None).run())
    await until(lambda: core.scans > 5000, task)
    task.cancel()
    assert served[:5] == [1, 2, 3, 4, 5]  # END services run at every scan


def test_speed_must_be_positive() -> None:
    with pytest.raises(ValueError, match="speed"):
        CellRuntime(CountingCore(), speed=0.0)
