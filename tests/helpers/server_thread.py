"""Our Modbus server (CountingCore, paced 1 ms scans) on a background thread, for raw-socket
tests, interop tests and any synchronous client. Start with `with ServerThread() as srv:`."""

from __future__ import annotations

import asyncio
import contextlib
import threading
from types import TracebackType

from protocols.modbus_server import ModbusServer, UnitIdPolicy
from protocols.pacing import CellRuntime, CountingCore, precise_event_loop


class ServerThread:
    def __init__(
        self,
        *,
        core: CountingCore | None = None,
        speed: float | None = 1.0,
        frame_timeout_s: float = 0.3,
        unit_policy: UnitIdPolicy = UnitIdPolicy.IGNORE,
    ) -> None:
        # The counter lives in D1000-D1009 so tests can use D0-D999 freely.
        self.core = core if core is not None else CountingCore(first=1000)
        self.speed = speed
        self.frame_timeout_s = frame_timeout_s
        self.unit_policy = unit_policy
        self.address: tuple[str, int] = ("", 0)
        self._ready = threading.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[None] | None = None
        self._thread = threading.Thread(target=self._run, name="modbus-server", daemon=True)
        self._error: BaseException | None = None

    def _run(self) -> None:
        runner = asyncio.Runner(loop_factory=precise_event_loop)
        with runner, contextlib.suppress(asyncio.CancelledError):
            runner.run(self._main())

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._task = asyncio.current_task()
        server = ModbusServer(
            self.core,
            port=0,
            frame_timeout_s=self.frame_timeout_s,
            unit_policy=self.unit_policy,
        )
        try:
            async with server:
                self.address = server.address
                self.server = server
                self._ready.set()
                await CellRuntime(self.core, speed=self.speed).run()
        except BaseException as exc:
            self._error = exc
            self._ready.set()
            raise

    def __enter__(self) -> ServerThread:
        self._thread.start()
        if not self._ready.wait(10):
            raise RuntimeError("Modbus server thread did not start")
        if self._error is not None:
            raise RuntimeError("Modbus server thread failed") from self._error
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
