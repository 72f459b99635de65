"""How the HMI reaches the PLC: a link carries register reads, writes and waits, nothing more.

`PlcClient` (hmi/client.py) speaks the register contract over any link, so the job runner is
one class whichever way it reaches the PLC:
- `ModbusLink`: Modbus TCP to a real FX3U or to `palletizer emulator` (pymodbus client);
- `LockstepLink`: an in-process cell for tests and benchmarks. Writes land in device memory
  between two scans (where the Modbus face applies them, at END of scan), reads see the
  memory as a Modbus read would, and `sleep` steps the cell in virtual time, so a job runs
  deterministically and as fast as the machine allows.

Neither link imports the emulator: `LockstepLink` takes any object shaped like a cell
(`SteppedCell`), so the HMI never loads a device model.
"""

from __future__ import annotations

import asyncio
import inspect
import logging
import math
import time
from collections.abc import Awaitable, Callable, Sequence
from typing import Any, Protocol

from pymodbus.client import AsyncModbusTcpClient
from pymodbus.exceptions import ModbusException, ModbusIOException

from cellspec.devices import parse_device
from hmi.errors import ConnectionLostError, ModbusRefusedError, NoAnswerError
from protocols.modbus_map import bit_address, register_address

# pymodbus logs a failed request at ERROR level together with a hex dump of the last frames;
# with no logging configured, Python's last-resort handler prints that to stderr, burying the
# one line the HMI prints. The links report every failure as an exception instead, so give
# pymodbus a NullHandler: an application that configures logging still sees its records.
logging.getLogger("pymodbus").addHandler(logging.NullHandler())


class Link(Protocol):
    """What `PlcClient` needs from a way to reach the PLC. Devices are FX3U names (D numbers
    for registers); times are in the link's clock (wall seconds over TCP, virtual in-process)."""

    def describe(self) -> str: ...
    async def open(self) -> None: ...
    async def close(self) -> None: ...
    async def read_registers(self, first: int, count: int) -> list[int]: ...
    async def write_registers(self, first: int, values: Sequence[int]) -> None: ...
    async def write_bit(self, device: str, value: bool) -> None: ...
    async def sleep(self, seconds: float) -> None: ...
    def now_s(self) -> float: ...


def _raise_if_cancelling() -> None:
    """pymodbus waits for a reply with asyncio.wait_for, which in Python 3.11 can swallow a
    cancel that races the reply (CPython gh-86296, fixed in 3.12): the caller then runs on as
    if nothing had asked it to stop (a SIGTERM'd `hmi home` homed to the end, `palletizer web`
    polled on after SIGTERM). Task.cancelling() still counts the request: honour it here, for
    every Modbus request of the HMI."""
    task = asyncio.current_task()
    if task is not None and task.cancelling():
        raise asyncio.CancelledError


class ModbusLink:
    """Modbus TCP (the FX3U's device assignment, protocols.modbus_map). retries=0: a request
    that times out is never sent twice (a move must not repeat)."""

    def __init__(
        self, *, host: str = "127.0.0.1", port: int = 5020, unit: int = 1, timeout_s: float = 3.0
    ) -> None:
        self.host, self.port, self.unit, self.timeout_s = host, port, unit, timeout_s
        self._client = AsyncModbusTcpClient(
            host, port=port, timeout=timeout_s, retries=0, reconnect_delay=0
        )

    def describe(self) -> str:
        return f"{self.host}:{self.port}"

    async def open(self) -> None:
        if not await self._client.connect():
            raise ConnectionLostError(f"cannot connect to the PLC at {self.describe()}")

    async def close(self) -> None:
        self._client.close()

    async def _call(self, what: str, request: Callable[[], Awaitable[Any]]) -> Any:
        try:
            try:
                response = await request()
            finally:
                _raise_if_cancelling()
        except (TimeoutError, ModbusIOException) as exc:
            if not self._client.connected:
                raise ConnectionLostError(
                    f"Modbus connection to {self.describe()} lost during {what}: {exc}"
                ) from exc
            raise NoAnswerError(
                f"no answer from unit {self.unit} at {self.describe()} within "
                f"{self.timeout_s:g} s ({what})",
                unit=self.unit,
                address=self.describe(),
                timeout_s=self.timeout_s,
            ) from exc
        except (ModbusException, OSError) as exc:
            raise ConnectionLostError(
                f"Modbus connection to {self.describe()} lost during {what}: {exc}"
            ) from exc
        if response.isError():
            raise ModbusRefusedError(f"PLC refused {what}: {response}")
        return response

    async def read_registers(self, first: int, count: int) -> list[int]:
        address = register_address(f"D{first}")
        resp = await self._call(
            f"read D{first}..D{first + count - 1}",
            lambda: self._client.read_holding_registers(address, count=count, device_id=self.unit),
        )
        return list(resp.registers)

    async def write_registers(self, first: int, values: Sequence[int]) -> None:
        address = register_address(f"D{first}")
        await self._call(
            f"write D{first}..D{first + len(values) - 1}",
            lambda: self._client.write_registers(address, list(values), device_id=self.unit),
        )

    async def write_bit(self, device: str, value: bool) -> None:
        address = bit_address(device)
        await self._call(
            f"write {device}",
            lambda: self._client.write_coil(address, value, device_id=self.unit),
        )

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(seconds)

    def now_s(self) -> float:
        return time.monotonic()


class CellMemory(Protocol):
    @property
    def d(self) -> Sequence[int]: ...
    def get_word(self, kind: str, index: int) -> int: ...
    def set_word(self, kind: str, index: int, value: int) -> None: ...
    def set_bit(self, kind: str, index: int, value: bool) -> None: ...


class SteppedCell(Protocol):
    """The shape of `emulator.cell.Cell` that `LockstepLink` uses."""

    @property
    def memory(self) -> CellMemory: ...
    @property
    def now_ns(self) -> int: ...
    @property
    def scan_period_ns(self) -> int: ...
    def step(self, scans: int = 1) -> object:
        """Run whole scans. May return an awaitable (a cell whose field runs in other
        processes steps asynchronously); the link awaits it."""
        ...


class LockstepLink:
    """An in-process cell in virtual time, timed as the Modbus face serves requests (at END of
    scan, one exchange after another): writes land between two scans; a read after a write
    first runs one scan, so it sees the program's answer to the write (over TCP the read is
    served at a later END than the write: the status block is refreshed by the program, and a
    read in the same gap would show a command as not yet pending). `sleep(s)` runs the scans of
    s seconds, at least one, so a polling loop always moves the cell on."""

    def __init__(self, cell: SteppedCell) -> None:
        self.cell = cell
        self._written = False  # a write since the last scan

    def describe(self) -> str:
        return "the in-process cell"

    async def open(self) -> None:
        pass

    async def close(self) -> None:
        pass

    async def read_registers(self, first: int, count: int) -> list[int]:
        if self._written:
            self._written = False
            await self._step(1)
        mem = self.cell.memory
        if first >= 0 and first + count <= len(mem.d):
            return list(mem.d[first : first + count])
        return [mem.get_word("D", i) for i in range(first, first + count)]  # names the device

    async def write_registers(self, first: int, values: Sequence[int]) -> None:
        mem = self.cell.memory
        for i, v in enumerate(values):
            mem.set_word("D", first + i, v)
        self._written = True

    async def write_bit(self, device: str, value: bool) -> None:
        ref = parse_device(device)
        self.cell.memory.set_bit(ref.kind, ref.index, value)
        self._written = True

    async def sleep(self, seconds: float) -> None:
        cell = self.cell
        await self._step(max(1, math.ceil(seconds * 1e9 / cell.scan_period_ns)))
        self._written = False

    async def _step(self, scans: int) -> None:
        result = self.cell.step(scans)
        if inspect.isawaitable(result):
            await result

    def now_s(self) -> float:
        return self.cell.now_ns / 1e9
