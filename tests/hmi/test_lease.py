"""The controller lease (issue 13 item 8), in lockstep on the in-process cell: one controller
commands at a time. Two clients share the cell through one link each; writes land between
scans as the Modbus face applies them.

Expected behaviour from docs/register-map.md ("How the lease works"): a command bit from a
non-owner is cleared and refused with D30 bit 15, nothing stops; cmd_stop is always taken; a
lease without a heartbeat for contract.LEASE_TIMEOUT_S is free again; take over forces it.
"""

from __future__ import annotations

import asyncio

import pytest

from emulator.cell import Cell
from hmi.client import LeaseHeldError, PlcClient
from hmi.job import run_job
from hmi.links import LockstepLink
from hmi.plan import plan_job
from protocols import contract
from tests.helpers.cell import alarm_code, command, flag, homed_cell, move_finished, run, set_move

A, B = 101, 202
BIT_LEASE = 1 << 15
LONG_X = (200_000, 0, 0, 0)  # 400 mm at 500 pls/mm, 2 s at 100 kHz
LONG_X_HZ = (100_000, 0, 0, 0)


def _owner(cell: Cell) -> int:
    return int(cell.memory.d[contract.INDEX["lease_owner"]])


def _take(cell: Cell, owner: int, *, take_over: bool = False) -> PlcClient:
    plc = PlcClient(LockstepLink(cell), owner_id=owner, take_over=take_over)
    asyncio.run(plc.__aenter__())
    return plc


def test_a_lease_is_granted_and_a_second_controller_is_refused_naming_the_owner() -> None:
    cell = homed_cell()
    _take(cell, A)
    assert _owner(cell) == A
    with pytest.raises(LeaseHeldError, match=f"owner {A}") as info:
        _take(cell, B)
    assert info.value.owner == A
    assert _owner(cell) == A


def test_a_raw_command_bit_from_a_non_owner_is_refused_and_stops_nothing() -> None:
    cell = homed_cell()
    _take(cell, A)
    set_move(cell, LONG_X, LONG_X_HZ)  # a client that does not name itself in command_from
    cell.step(5)
    assert not flag(cell, "cmd_move"), "taken (cleared)"
    assert alarm_code(cell) == BIT_LEASE and not flag(cell, "st_moving")
    command(cell, "cmd_home")
    cell.step(5)
    assert not flag(cell, "st_homing") and alarm_code(cell) == BIT_LEASE


class ForeignHome(LockstepLink):
    """The owner's link; another controller sets cmd_home (a raw bit) once, `at_s` into the
    run (between two scans, as a Modbus write lands)."""

    def __init__(self, cell: Cell, at_s: float) -> None:
        super().__init__(cell)
        self.at_s = at_s
        self.sent_at_s: float | None = None

    async def sleep(self, seconds: float) -> None:
        await super().sleep(seconds)
        if self.sent_at_s is None and self.now_s() >= self.at_s:
            self.sent_at_s = self.now_s()
            command(self.cell, "cmd_home")  # type: ignore[arg-type]


def test_the_owner_moves_and_a_foreign_home_during_its_move_aborts_nothing() -> None:
    cell = homed_cell()
    link = ForeignHome(cell, at_s=cell.now_ns / 1e9 + 1.0)  # 1 s into a 2 s move

    async def main() -> None:
        async with PlcClient(link, owner_id=A) as plc:
            st = await plc.move(LONG_X, LONG_X_HZ, timeout_s=30)
            assert link.sent_at_s is not None and st.positions_pls == LONG_X
            assert st.alarm_code == BIT_LEASE  # refused, visible, and nothing stopped
            await plc.grip()  # the owner's next command is not taken for a refusal
            await plc.command("cmd_home")  # the owner's own home is taken
            await plc.wait_for(lambda s: s.homed, what="homing", timeout_s=60, command="cmd_home")

    asyncio.run(main())
    cell.step(1)  # the PLC answers the release request in its next scan
    assert _owner(cell) == 0, "released on exit"


def test_cmd_stop_from_anybody_is_taken() -> None:
    cell = homed_cell()
    _take(cell, A)
    anybody = PlcClient(LockstepLink(cell))  # no lease
    set_move(cell, LONG_X, LONG_X_HZ)
    cell.memory.d[contract.INDEX["command_from"]] = A  # the owner's move
    cell.step(300)
    assert flag(cell, "st_moving")
    st = asyncio.run(anybody.stop())
    assert not st.flag("st_moving") and st.positions_pls != LONG_X


def test_a_lease_without_heartbeat_expires_and_take_over_forces_it() -> None:
    cell = homed_cell()
    _take(cell, A)  # and never renewed: the client is not polled any more
    steps = run(cell, lambda c: _owner(c) == 0, 10_000)
    assert _owner(cell) == 0
    assert contract.LEASE_TIMEOUT_S * 1000 <= steps <= (contract.LEASE_TIMEOUT_S + 0.2) * 1000
    _take(cell, A)
    _take(cell, B, take_over=True)
    assert _owner(cell) == B


def test_a_polling_owner_keeps_its_lease_through_a_long_wait() -> None:
    cell = homed_cell()

    async def main() -> None:
        async with PlcClient(LockstepLink(cell), owner_id=A, settle_fraction=0.9) as plc:
            await plc.move(LONG_X, LONG_X_HZ, timeout_s=30, expected_s=2.0)
            await plc.move((0, 0, 0, 0), LONG_X_HZ, timeout_s=30, expected_s=2.0)
            assert _owner(cell) == A
            with pytest.raises(LeaseHeldError):
                await PlcClient(LockstepLink(cell), owner_id=B).__aenter__()

    asyncio.run(main())


def test_a_job_sets_job_active_and_clears_it_when_done() -> None:
    cell = homed_cell()
    job = plan_job(cell.desc, boxes=1)
    seen: list[bool] = []

    async def main() -> None:
        async with PlcClient(LockstepLink(cell), owner_id=A, settle_fraction=0.9) as plc:
            await run_job(plc, job, on_progress=lambda p: seen.append(flag(cell, "job_active")))

    asyncio.run(main())
    assert seen and all(seen)
    assert not flag(cell, "job_active") and not flag(cell, "job_active_view")
    assert move_finished(cell)
