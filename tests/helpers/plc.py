"""The HMI's contract driver (`hmi.client.PlcClient`) over an in-process cell, for sync tests."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from typing import TypeVar

from emulator.cell import Cell
from hmi.client import PlcClient
from hmi.links import LockstepLink

T = TypeVar("T")


def with_plc(cell: Cell, op: Callable[[PlcClient], Awaitable[T]], *, settle: float = 0.9) -> T:
    """Run `op(plc)` against `cell` in lockstep (virtual time) and return its result."""

    async def main() -> T:
        async with PlcClient(LockstepLink(cell), settle_fraction=settle) as plc:
            return await op(plc)

    return asyncio.run(main())


def plc_home(cell: Cell, *, timeout_s: float = 120.0) -> None:
    """Home through the contract (PlcClient in lockstep); raises on an alarm or a time-out."""
    with_plc(cell, lambda plc: plc.home(timeout_s=timeout_s))


def plc_move(
    cell: Cell,
    target: tuple[int, int, int, int],
    freqs_hz: tuple[int, int, int, int],
    *,
    timeout_s: float = 120.0,
) -> None:
    """One linked move through the contract; asserts the PLC's current values arrived."""
    st = with_plc(cell, lambda plc: plc.move(target, freqs_hz, timeout_s=timeout_s))
    assert st.positions_pls == target, f"move to {target} ended at {st.positions_pls}"
