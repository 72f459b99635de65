"""The cell served over Modbus TCP on a free loopback port, on a background thread, for a
client under test in the same test (sync or async): `with ServedCell(cell) as srv:` and
connect to `srv.host`, `srv.port`.

The cell runs paced (`speed` × real time; 1 for a client with wall-clock time-outs) or free
(`speed=None`, as fast as the machine allows). The test thread must not touch the cell while
it runs: `srv.call(fn)` runs `fn(cell)` at the END of the next scan on the server's thread
and returns its result, so `srv.call(lambda c: c.press_estop())` or `srv.fault("estop")`
lands between two scans, exactly where a Modbus write would. The trace samples at every END.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections import deque
from collections.abc import Callable, Iterable
from types import TracebackType
from typing import Any, TypeVar

from emulator.cell import Cell
from palletizer.hil.faults import apply_fault
from palletizer.hil.trace import Trace
from protocols.modbus_server import ModbusServer
from protocols.pacing import CellRuntime, precise_event_loop

T = TypeVar("T")
CALL_TIMEOUT_S = 10.0  # hang guard for call(): a paced cell runs a scan every scan period


class ServedCell:
    """A cell, its Modbus TCP server on 127.0.0.1:<free port>, and its runtime, on a thread."""

    def __init__(
        self, cell: Cell, *, speed: float | None = 1.0, signals: Iterable[str] = ("flags",)
    ) -> None:
        self.cell = cell
        self.speed = speed
        self.trace = Trace(cell, list(signals))
        self.host = "127.0.0.1"
        self.port = 0
        self._calls: deque[Callable[[], None]] = deque()
        self._ready = threading.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[None] | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="hil-emulator", daemon=True)

    def _end_service(self) -> None:
        calls = self._calls
        while calls:
            calls.popleft()()

    def _run(self) -> None:
        with (
            asyncio.Runner(loop_factory=precise_event_loop) as runner,
            contextlib.suppress(asyncio.CancelledError),
        ):
            runner.run(self._main())

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._task = asyncio.current_task()
        server = ModbusServer(self.cell, host=self.host, port=0)
        try:
            async with server:
                self.host, self.port = server.address
                self.cell.end_services.append(self._end_service)
                self.trace.attach()
                self._ready.set()
                await CellRuntime(self.cell, speed=self.speed).run()
        except BaseException as exc:
            self._error = exc
            self._ready.set()
            raise

    def call(self, fn: Callable[[Cell], T]) -> T:
        """Run fn(cell) at the END of the next scan (on the server thread); its result."""
        done = threading.Event()
        box: list[Any] = []

        def run() -> None:
            try:
                box.append(fn(self.cell))
            except BaseException as exc:  # handed to the caller
                box.append(exc)
                box.append(None)
            done.set()

        self._calls.append(run)
        if not done.wait(CALL_TIMEOUT_S):
            raise TimeoutError("the served cell did not reach an END in time")
        if len(box) == 2:
            raise box[0]
        result: T = box[0]
        return result

    def fault(self, name: str, axis: str | None = None) -> None:
        """Apply a fault of the table at the next END."""
        self.call(lambda c: apply_fault(c, name, axis))

    def __enter__(self) -> ServedCell:
        self._thread.start()
        if not self._ready.wait(10) or self._error is not None:
            raise RuntimeError(f"the emulator server did not start: {self._error!r}")
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._loop is not None and self._task is not None:
            self._loop.call_soon_threadsafe(self._task.cancel)
        self._thread.join(10)
        self.trace.detach()
        with contextlib.suppress(ValueError):
            self.cell.end_services.remove(self._end_service)
