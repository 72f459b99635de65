"""The HMI's view of the PLC: the register contract over a link, nothing else.

`PlcClient` drives the palletizer program through the devices of `protocols.contract`, over a
link (hmi/links.py): Modbus TCP to a real FX3U or `palletizer emulator`, or an in-process cell
in lockstep for tests and benchmarks. It is the one driver of the contract: the same rules hold
whichever way it reaches the PLC.

Rules that matter to an operator:
- a command is written once. If the connection fails while a command is in flight the client
  raises `ConnectionLostError` and never resends it (the PLC may or may not have seen it);
- an alarm seen while waiting raises `PlcAlarmError` with the alarm bits spelled out, once the
  PLC has taken the command (an alarm before it may be one the command clears);
- every wait has a timeout (`HmiTimeoutError`), in the link's clock;
- with an `owner_id` the client holds the PLC's controller lease while it is open
  (docs/register-map.md, "How the lease works"): it takes the lease on entry (refused with
  `LeaseHeldError` naming the owner, unless `take_over`), renews it every
  `contract.LEASE_HEARTBEAT_S` of its waits, names itself in `command_from` before each command
  and releases the lease on exit. Without one it commands as before (taken while no lease is
  held).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Self

from cellspec.devices import to_s32
from hmi.errors import (
    ConnectionLostError,
    HmiError,
    HmiTimeoutError,
    LeaseHeldError,
    ModbusRefusedError,
    NoAnswerError,
    PlcAlarmError,
    PlcRefusedError,
)
from hmi.links import Link, LockstepLink, ModbusLink
from protocols import contract

__all__ = [
    "ConnectionLostError",
    "HmiError",
    "HmiTimeoutError",
    "LeaseHeldError",
    "LockstepLink",
    "ModbusLink",
    "ModbusRefusedError",
    "NoAnswerError",
    "PlcAlarmError",
    "PlcClient",
    "PlcRefusedError",
    "PlcStatus",
    "Pulses4",
]

Pulses4 = tuple[int, int, int, int]
HOME_TIMEOUT_S = 600.0  # homing's default allowance, PLC seconds at real time (ours)


@dataclass(frozen=True, slots=True)
class PlcStatus:
    """One consistent poll of the PLC (all read in one request, so from one scan)."""

    bits: int  # M10-M41, bit n = M(10 + n)
    alarm_code: int
    targets_pls: Pulses4
    positions_pls: Pulses4
    boxes_placed: int
    lease_owner: int = 0  # 0: free
    lease_age_s: float = 0.0  # since the owner's last heartbeat

    def flag(self, name: str) -> bool:
        return bool(self.bits >> (contract.INDEX[name] - contract.STATUS_BITS_FIRST_M) & 1)

    @property
    def homed(self) -> bool:
        return self.flag("st_homed")

    @property
    def alarm(self) -> bool:
        return self.flag("st_alarm")

    def describe(self) -> str:
        """Several lines for an operator: the state first (NOT HOMED in capitals when the
        current values are not referenced), then flags, alarms and positions."""
        names = [e.name for e in contract.COMMANDS + contract.STATUS if e.words == 1]
        on = [n for n in names if n.startswith(("st_", "cmd_")) and self.flag(n)]
        alarms = ", ".join(contract.describe_alarm(self.alarm_code)) or "none"
        pos = " ".join(f"{a}={p}" for a, p in zip(contract.AXES, self.positions_pls, strict=True))
        if self.homed:
            state = "homed"
            where = "positions (pls)"
        else:
            # st_homed drops at power-on, at an e-stop and at a drive alarm (the servos let go
            # of their droop): the current values no longer say where the axes stand
            state = "NOT HOMED (home with `palletizer hmi home`)"
            where = "positions (pls, UNREFERENCED: not homed, they do not say where the axes are)"
        for flag, text in (("st_homing", "homing"), ("st_moving", "moving"),
                           ("st_estop", "EMERGENCY STOP"), ("st_alarm", "ALARM")):  # fmt: skip
            if self.flag(flag):
                state += f", {text}"
        lease = (
            f"held by controller {self.lease_owner} (heartbeat {self.lease_age_s:.1f} s ago)"
            if self.lease_owner
            else "free"
        )
        return (
            f"state: {state}\nflags: {' '.join(on) or '-'}\nalarms: {alarms}\n{where}: {pos}"
            f"\nlease: {lease}"
        )


def _s32(lo: int, hi: int) -> int:
    return to_s32(lo | (hi << 16))


def _words32(values: Sequence[int]) -> list[int]:
    out: list[int] = []
    for v in values:
        out += [v & 0xFFFF, (v >> 16) & 0xFFFF]
    return out


class PlcClient:
    """Async driver of the palletizer program over a link. Use as
    `async with PlcClient(ModbusLink(host=..., port=...)) as plc:` or
    `async with PlcClient(LockstepLink(cell)) as plc:`."""

    def __init__(
        self,
        link: Link,
        *,
        poll_interval_s: float = 0.0,
        settle_fraction: float = 0.0,
        owner_id: int | None = None,
        take_over: bool = False,
    ) -> None:
        """`settle_fraction`: the part of a move's expected duration (`move(expected_s=)`) not
        polled. 0 over TCP, where the PLC's pace is not known; e.g. 0.9 in lockstep, where it
        saves most polls and changes nothing (the scans run all the same). `owner_id`
        (1-65535): hold the controller lease while open; `take_over`: take it from whoever
        holds it."""
        if not 0.0 <= settle_fraction < 1.0:
            raise ValueError(f"settle_fraction {settle_fraction} must lie in [0, 1)")
        if owner_id is not None and not 1 <= owner_id <= 0xFFFF:
            raise ValueError(f"owner_id {owner_id} must lie in 1..65535")
        self.link = link
        self.poll_interval_s = poll_interval_s
        self.settle_fraction = settle_fraction
        self.owner_id = owner_id
        self.take_over = take_over
        self._holding = False
        self._renewed_s = 0.0

    async def __aenter__(self) -> Self:
        await self.link.open()
        if self.owner_id is not None:
            try:
                await self.acquire(take_over=self.take_over)
            except BaseException:
                await self.link.close()
                raise
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:  # a cancelled client may have a request in flight: its lease expires instead
            if self._holding and exc_type is not asyncio.CancelledError:
                with contextlib.suppress(HmiError):
                    await self.release_lease()
        finally:
            await self.link.close()

    # ---- the controller lease ----
    async def _lease_request(self, op: int) -> None:
        assert self.owner_id is not None
        await self.write_registers(contract.INDEX["lease_request_id"], [self.owner_id, op])
        self._renewed_s = self.link.now_s()

    async def acquire(self, *, take_over: bool = False, timeout_s: float = 5.0) -> None:
        """Take the lease (or take it over). Raises `LeaseHeldError` when another controller
        holds it and renews it; a lease whose heartbeat stopped (older than
        `contract.LEASE_STALE_S`) is waited for until it expires. `HmiTimeoutError` when the
        PLC does not answer."""
        op = contract.LEASE_TAKE_OVER if take_over else contract.LEASE_TAKE
        await self._lease_request(op)
        first = contract.INDEX["lease_owner"]
        deadline = self.link.now_s() + timeout_s + 2 * contract.LEASE_TIMEOUT_S
        while True:
            owner, age, req_id, _op = await self.read_registers(first, 4)
            if owner == self.owner_id:
                self._holding = True
                return
            answered = req_id != self.owner_id
            if answered and owner != 0 and age / 10 < contract.LEASE_STALE_S:
                raise LeaseHeldError(owner, age / 10)
            if answered:  # free again, or a stale lease still to expire: ask again
                await self._lease_request(op)
            if self.link.now_s() > deadline:
                if owner != 0:
                    raise LeaseHeldError(owner, age / 10)
                raise HmiTimeoutError("the PLC did not answer the lease request in time")
            await self.link.sleep(max(self.poll_interval_s, 0.05))

    async def release_lease(self) -> None:
        if self._holding:
            self._holding = False
            await self._lease_request(contract.LEASE_RELEASE)

    async def _heartbeat(self, st: PlcStatus | None = None) -> None:
        """Renew the lease when due; raise if another controller took it over."""
        if not self._holding:
            return
        if st is not None and st.lease_owner not in (0, self.owner_id):
            self._holding = False
            raise LeaseHeldError(st.lease_owner, st.lease_age_s, lost=True)
        due = self.link.now_s() - self._renewed_s >= contract.LEASE_HEARTBEAT_S
        if st is not None:  # the PLC's own clock too (an emulator may run faster than ours)
            due = due or st.lease_owner == 0 or st.lease_age_s >= contract.LEASE_HEARTBEAT_S
        if due:
            await self._lease_request(contract.LEASE_TAKE)

    async def _sleep(self, seconds: float) -> None:
        """The link's sleep, cut into heartbeat periods while the lease is held."""
        while seconds > 0.0:
            chunk = min(seconds, contract.LEASE_HEARTBEAT_S) if self._holding else seconds
            await self.link.sleep(chunk)
            seconds -= chunk
            await self._heartbeat()

    # ---- raw access, each a single request ----
    async def read_registers(self, first: int, count: int) -> list[int]:
        return await self.link.read_registers(first, count)

    async def write_registers(self, first: int, values: Sequence[int]) -> None:
        await self.link.write_registers(first, values)

    async def write_bit(self, device: str, value: bool) -> None:
        await self.link.write_bit(device, value)

    # ---- the contract ----
    async def status(self) -> PlcStatus:
        words = await self.read_registers(contract.POLL_FIRST, contract.POLL_COUNT)

        def s32(device: str) -> int:
            i = contract.INDEX[device] - contract.POLL_FIRST
            return _s32(words[i], words[i + 1])

        def word(name: str) -> int:
            return words[contract.INDEX[name] - contract.POLL_FIRST]

        st = PlcStatus(
            bits=s32("status_bits") & 0xFFFFFFFF,
            alarm_code=word("alarm_code"),
            targets_pls=tuple(s32(f"target_{a}") for a in contract.AXES),  # type: ignore[arg-type]
            positions_pls=tuple(s32(f"position_{a}") for a in contract.AXES),  # type: ignore[arg-type]
            boxes_placed=word("boxes_placed_view"),
            lease_owner=word("lease_owner"),
            lease_age_s=word("lease_age") / 10,
        )
        await self._heartbeat(st)
        return st

    async def command(self, name: str) -> None:
        unleased = name in contract.UNLEASED_COMMANDS
        await self.command_bit(contract.BY_NAME[name].device, unleased=unleased)

    async def command_bit(self, device: str, *, unleased: bool = False) -> None:
        """Set a command bit; while holding the lease, name this controller in command_from
        first (cmd_stop and cmd_estop need not: they are always taken)."""
        if self._holding and not unleased:
            assert self.owner_id is not None
            await self.write_registers(contract.INDEX["command_from"], [self.owner_id])
        await self.write_bit(device, True)

    async def set_job_active(self, active: bool) -> None:
        await self.write_bit(contract.BY_NAME["job_active"].device, active)

    async def wait_for(
        self,
        done: Callable[[PlcStatus], bool],
        *,
        what: str,
        timeout_s: float,
        command: str | None = None,
        settle_s: float = 0.0,
    ) -> PlcStatus:
        """Poll until `done(status)`; raise on a fault or a refusal, or on timeout.

        While `command` is still ON the PLC has not taken it yet, so neither `done` (it may
        describe an old move) nor the alarm (homing clears a limit-switch alarm) is judged yet.
        When the PLC has taken it, a refusal bit (D30 bits outside `STOPS_MOTION_MASK`; the
        program clears them when it accepts a command) means this command was refused:
        `PlcRefusedError`. After that only the faults count: a refusal of somebody else's
        command later on (a double click on another HMI) stops nothing, so it is no reason
        to give up this wait. `settle_s`: a time in which the PLC cannot be done (most of a
        move of known length), waited before polling."""
        link = self.link
        deadline = link.now_s() + timeout_s
        if settle_s > 0.0:
            await self._sleep(settle_s)
        taken = command is None
        while True:
            st = await self.status()
            pending = command is not None and st.flag(command)
            if not pending and not taken:
                taken = True
                refusals = st.alarm_code & ~contract.STOPS_MOTION_MASK
                if self._holding and st.lease_owner == self.owner_id:
                    refusals &= ~(1 << contract.LEASE_REFUSAL_BIT)  # another controller's, not ours
                if refusals:
                    raise PlcRefusedError(st.alarm_code, what)
            if not pending and st.alarm_code & contract.STOPS_MOTION_MASK:
                raise PlcAlarmError(st.alarm_code, what)
            if not pending and done(st):
                return st
            if link.now_s() > deadline:
                raise HmiTimeoutError(f"{what} did not finish within {timeout_s:.1f} s")
            await link.sleep(self.poll_interval_s)

    async def home(self, *, timeout_s: float = HOME_TIMEOUT_S) -> PlcStatus:
        await self.command("cmd_home")
        return await self.wait_for(
            lambda s: s.homed and not s.flag("st_homing"),
            what="homing",
            timeout_s=timeout_s,
            command="cmd_home",
        )

    async def move(
        self, targets: Pulses4, freqs_hz: Pulses4, *, timeout_s: float, expected_s: float = 0.0
    ) -> PlcStatus:
        """One linked absolute move (eqs. 17-18 frequencies given). Written once, never resent.
        `expected_s`: the planned duration (PLC time), see `settle_fraction`."""
        await self.write_registers(contract.INDEX["target_x"], _words32(targets))
        await self.write_registers(contract.INDEX["freq_x"], _words32(freqs_hz))
        await self.command("cmd_move")
        return await self.wait_for(
            lambda s: s.flag("st_move_done") and not s.flag("st_moving"),
            what=f"move to {targets}",
            timeout_s=timeout_s,
            command="cmd_move",
            settle_s=self.settle_fraction * expected_s,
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
        link = self.link
        deadline = link.now_s() + timeout_s
        while True:
            st = await self.status()
            if not st.flag("cmd_reset") and not st.alarm:
                return st
            if link.now_s() > deadline:
                raise PlcAlarmError(st.alarm_code, "reset (the cause is still present)")
            await link.sleep(self.poll_interval_s)

    async def stop(self, *, timeout_s: float = 5.0, still_s: float = 0.05) -> PlcStatus:
        """Send `cmd_stop` (a decelerating stop of a move or homing) and wait until the axes
        stand: the PLC has taken the command, reports neither a move nor homing, and shows the
        same current values in two polls `still_s` apart. Raises `HmiTimeoutError` after
        `timeout_s` (in the link's clock)."""
        await self.command("cmd_stop")
        link = self.link
        deadline = link.now_s() + timeout_s
        last: PlcStatus | None = None
        while True:
            st = await self.status()
            idle = not (st.flag("cmd_stop") or st.flag("st_moving") or st.flag("st_homing"))
            if idle and last is not None and st.positions_pls == last.positions_pls:
                return st
            if link.now_s() > deadline:
                raise HmiTimeoutError(f"the axes did not stop within {timeout_s:g} s")
            last = st if idle else None
            await link.sleep(still_s)

    async def clear_box_count(self) -> None:
        await self.write_registers(contract.INDEX["boxes_placed"], [0])
