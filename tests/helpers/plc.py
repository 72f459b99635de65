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
