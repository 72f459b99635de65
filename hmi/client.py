"""The HMI's view of the PLC: the register contract over Modbus TCP, nothing else.

Everything here goes through Modbus requests to the addresses of `protocols.modbus_map` and the
devices of `protocols.contract`, so it drives a real FX3U running the same program just the same.

Rules that matter to an operator:
- a command is written once. If the connection fails while a command is in flight the client
  raises `ConnectionLostError` and never resends it (the PLC may or may not have seen it);
- an alarm seen while waiting raises `PlcAlarmError` with the alarm bits spelled out;
- every wait has a timeout (`HmiTimeoutError`).
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Self

from pymodbus.client import AsyncModbusTcpClient
from pymodbus.exceptions import ModbusException

from cellspec.errors import PalletizerError
from protocols import contract
from protocols.modbus_map import bit_address, register_address

Pulses4 = tuple[int, int, int, int]

# pymodbus logs a failed request at ERROR level together with a hex dump of the last frames;
# with no logging configured, Python's last-resort handler prints that to stderr, burying the
# one line the HMI prints. This client reports every failure as an exception instead, so give
# pymodbus a NullHandler: an application that configures logging still sees its records.
logging.getLogger("pymodbus").addHandler(logging.NullHandler())


class HmiError(PalletizerError):
    """Something the HMI cannot carry on from; the job stops."""


class ConnectionLostError(HmiError):
    """The Modbus connection failed; an in-flight command is not resent."""


class PlcAlarmError(HmiError):
    """The PLC reports an alarm (its own or a drive's)."""

    def __init__(self, code: int, while_doing: str) -> None:
        meanings = ", ".join(contract.describe_alarm(code)) or "unknown"
        super().__init__(f"PLC alarm while {while_doing}: D30 = 0x{code:04X} ({meanings})")
        self.code = code


class HmiTimeoutError(HmiError):
    """A command did not finish in time."""


class ModbusRefusedError(HmiError):
    """The PLC answered a request with a Modbus exception."""


@dataclass(frozen=True, slots=True)
class PlcStatus:
    """One consistent poll of the PLC (all read in one request, so from one scan)."""

    bits: int  # M10-M41, bit n = M(10 + n)
    alarm_code: int
    targets_pls: Pulses4
    positions_pls: Pulses4
    boxes_placed: int

    def flag(self, name: str) -> bool:
        return bool(self.bits >> (contract.INDEX[name] - contract.STATUS_BITS_FIRST_M) & 1)

    @property
    def homed(self) -> bool:
        return self.flag("st_homed")

    @property
    def alarm(self) -> bool:
        return self.flag("st_alarm")

    def describe(self) -> str:
        names = [e.name for e in contract.COMMANDS + contract.STATUS if e.words == 1]
        on = [n for n in names if n.startswith(("st_", "cmd_")) and self.flag(n)]
        alarms = ", ".join(contract.describe_alarm(self.alarm_code)) or "none"
        pos = " ".join(f"{a}={p}" for a, p in zip(contract.AXES, self.positions_pls, strict=True))
        return f"flags: {' '.join(on) or '-'}\nalarms: {alarms}\npositions (pls): {pos}"


def _s32(lo: int, hi: int) -> int:
    v = lo | (hi << 16)
    return v - (1 << 32) if v & 0x80000000 else v


def _words32(values: Sequence[int]) -> list[int]:
    out: list[int] = []
    for v in values:
        out += [v & 0xFFFF, (v >> 16) & 0xFFFF]
    return out


class PlcClient:
    """Async client for the palletizer program. Use as `async with PlcClient(...) as plc:`."""

    def __init__(
        self,
        *,
        host: str = "127.0.0.1",
        port: int = 5020,
        unit: int = 1,
        timeout_s: float = 3.0,
        poll_interval_s: float = 0.0,
    ) -> None:
        self.host = host
        self.port = port
        self.unit = unit
        self.poll_interval_s = poll_interval_s
        # retries=0: a request that times out is never sent twice (a move must not repeat).
        self._client = AsyncModbusTcpClient(
            host, port=port, timeout=timeout_s, retries=0, reconnect_delay=0
        )

    async def __aenter__(self) -> Self:
        if not await self._client.connect():
            raise ConnectionLostError(f"cannot connect to the PLC at {self.host}:{self.port}")
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._client.close()

    # ---- raw access, each a single request ----
    async def _call(self, what: str, request: Callable[[], Awaitable[Any]]) -> Any:
        try:
            response = await request()
        except (TimeoutError, ModbusException, OSError) as exc:
            raise ConnectionLostError(
                f"Modbus connection to {self.host}:{self.port} lost during {what}: {exc}"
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

    # ---- the contract ----
    async def status(self) -> PlcStatus:
        words = await self.read_registers(contract.POLL_FIRST, contract.POLL_COUNT)

        def s32(device: str) -> int:
            i = contract.INDEX[device] - contract.POLL_FIRST
            return _s32(words[i], words[i + 1])

        boxes_i = contract.INDEX["boxes_placed_view"] - contract.POLL_FIRST
        alarm_i = contract.INDEX["alarm_code"] - contract.POLL_FIRST
        return PlcStatus(
            bits=s32("status_bits") & 0xFFFFFFFF,
            alarm_code=words[alarm_i],
            targets_pls=tuple(s32(f"target_{a}") for a in contract.AXES),  # type: ignore[arg-type]
            positions_pls=tuple(s32(f"position_{a}") for a in contract.AXES),  # type: ignore[arg-type]
            boxes_placed=words[boxes_i],
        )

    async def command(self, name: str) -> None:
        entry = contract.BY_NAME[name]
        await self.write_bit(entry.device, True)

    async def wait_for(
        self,
        done: Callable[[PlcStatus], bool],
        *,
        what: str,
        timeout_s: float,
        command: str | None = None,
    ) -> PlcStatus:
        """Poll until `done(status)`; raise on alarm or timeout. While `command` is still ON
        the PLC has not taken it yet, so neither `done` (it may describe an old move) nor the
        alarm (homing clears a limit-switch alarm) is judged yet."""
        deadline = time.monotonic() + timeout_s
        while True:
            st = await self.status()
            pending = command is not None and st.flag(command)
            if st.alarm and not pending:  # once taken: an alarm before may be one it clears
                raise PlcAlarmError(st.alarm_code, what)
            if not pending and done(st):
                return st
            if time.monotonic() > deadline:
                raise HmiTimeoutError(f"{what} did not finish within {timeout_s:.1f} s")
            await asyncio.sleep(self.poll_interval_s)

    async def home(self, *, timeout_s: float = 600.0) -> PlcStatus:
        await self.command("cmd_home")
        return await self.wait_for(
            lambda s: s.homed and not s.flag("st_homing"),
            what="homing",
            timeout_s=timeout_s,
            command="cmd_home",
        )

    async def move(self, targets: Pulses4, freqs_hz: Pulses4, *, timeout_s: float) -> PlcStatus:
        """One linked absolute move (eqs. 17-18 frequencies given). Written once, never resent."""
        await self.write_registers(contract.INDEX["target_x"], _words32(targets))
        await self.write_registers(contract.INDEX["freq_x"], _words32(freqs_hz))
        await self.command("cmd_move")
        return await self.wait_for(
            lambda s: s.flag("st_move_done") and not s.flag("st_moving"),
            what=f"move to {targets}",
            timeout_s=timeout_s,
            command="cmd_move",
        )

    async def grip(self, *, timeout_s: float = 10.0) -> PlcStatus:
        await self.command("cmd_grip")
        return await self.wait_for(
            lambda s: s.flag("st_gripped"), what="grip", timeout_s=timeout_s, command="cmd_grip"
        )

    async def release(self, *, timeout_s: float = 10.0) -> PlcStatus:
        await self.command("cmd_release")
        return await self.wait_for(
            lambda s: not s.flag("st_gripped"),
            what="release",
            timeout_s=timeout_s,
            command="cmd_release",
        )

    async def reset(self, *, timeout_s: float = 10.0) -> PlcStatus:
        """Reset alarms. Returns the status after the reset; raises if the alarm stays."""
        await self.command("cmd_reset")
        await asyncio.sleep(0)
        deadline = time.monotonic() + timeout_s
        while True:
            st = await self.status()
            if not st.flag("cmd_reset") and not st.alarm:
                return st
            if time.monotonic() > deadline:
                raise PlcAlarmError(st.alarm_code, "reset (the cause is still present)")
            await asyncio.sleep(self.poll_interval_s)

    async def clear_box_count(self) -> None:
        await self.write_registers(contract.INDEX["boxes_placed"], [0])
