"""After ANY sequence of writes, cmd_reset then cmd_home recovers the cell (issue 13 item 5).

Hypothesis writes random values to random devices of the running cell, as a Modbus client
does: each write is applied at END of a scan (an END service, where the Modbus face applies
requests), between random runs of scans. The devices are the ones that matter: every device
the shipped program names, the register contract's, the program's own (M460-M499,
D150-D199) and the built-in positioning's special devices (M8338-M8369, D8340-D8369). Then an
HMI (PlcClient over LockstepLink, taking the lease over, as `--take-over` does) resets, homes,
and a short move must arrive exactly.

The suite runs a few examples; `--runslow` runs the long version.
"""

from __future__ import annotations

import asyncio
import re
from collections.abc import Callable
from importlib import resources

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from emulator.cell import Cell
from hmi.client import PlcAlarmError, PlcClient
from hmi.links import LockstepLink
from protocols import contract
from tests.helpers.cell import homed_cell

PROGRAM = resources.files("emulator.cell").joinpath("programs/palletizer.il").read_text("utf-8")
BIT_LIMIT = 1 << 4  # a limit switch still ON after reset: cmd_home runs off it (RECOVERY row)
SHORT_MOVE = ((1_000, 2_000, -1_000, 500), (10_000, 20_000, 10_000, 5_000))
OWNER = 4242


def _program_devices() -> tuple[set[tuple[str, int]], set[tuple[str, int]]]:
    """(bit devices, word devices) named in the program text, plus the fixed sets above."""
    text = "\n".join(line.split(";")[0] for line in PROGRAM.splitlines())
    bits: set[tuple[str, int]] = set()
    words: set[tuple[str, int]] = set()
    for kind, digits in re.findall(r"(?<![KHE\w])([MYDT])(\d+)\b", text):
        if kind == "M":
            bits.add(("M", int(digits)))
        elif kind == "Y":
            bits.add(("Y", int(digits, 8)))
        elif kind == "D":
            words.update({("D", int(digits)), ("D", int(digits) + 1)})  # 32-bit pairs too
        else:
            words.add(("TN", int(digits)))
    for e in contract.ENTRIES:
        (bits if e.ref.kind == "M" else words).add((e.ref.kind, e.ref.index))
    bits.update(("M", i) for i in range(460, 500))
    bits.update(("M", i) for i in range(8338, 8370))
    words.update(("D", i) for i in range(150, 200))
    words.update(("D", i) for i in range(8340, 8370))
    return bits, words


BITS, WORDS = (sorted(s) for s in _program_devices())
WORD_VALUES = st.one_of(
    st.sampled_from([0, 1, 0xFFFF, 0x7FFF, 0x8000, 400_000 & 0xFFFF, 400_000 >> 16, 50_000]),
    st.integers(0, 0xFFFF),
)
WRITE = st.one_of(
    st.tuples(st.sampled_from(BITS), st.integers(0, 1)),
    st.tuples(st.sampled_from(WORDS), WORD_VALUES),
)
# (device, value, scans to run after it)
SEQUENCE = st.lists(st.tuples(WRITE, st.integers(0, 400)), min_size=1, max_size=25)


class EndWrites:
    """An END service: applies the queued write at END of the next scan, once."""

    def __init__(self, cell: Cell) -> None:
        self.cell = cell
        self.queued: tuple[tuple[str, int], int] | None = None

    def __call__(self) -> None:
        if self.queued is not None:
            (kind, index), value = self.queued
            self.queued = None
            mem = self.cell.memory
            if kind in ("M", "Y"):
                mem.set_bit(kind, index, bool(value))
            else:
                mem.set_word(kind, index, value)


def _write_then_recover(writes: list[tuple[tuple[tuple[str, int], int], int]]) -> None:
    cell = homed_cell()
    service = EndWrites(cell)
    cell.end_services.append(service)
    for write, scans in writes:
        service.queued = write
        cell.step(1 + scans)
    cell.end_services.remove(service)

    async def recover() -> None:
        async with PlcClient(
            LockstepLink(cell), owner_id=OWNER, take_over=True, settle_fraction=0.9
        ) as plc:
            try:
                await plc.reset()
            except PlcAlarmError as exc:
                assert exc.code == BIT_LIMIT, f"reset left {exc}"  # home clears it
            await plc.home(timeout_s=120.0)
            target, freqs = SHORT_MOVE
            st_ = await plc.move(target, freqs, timeout_s=30.0)
            assert st_.positions_pls == target and st_.alarm_code == 0

    asyncio.run(recover())


def _fuzz(examples: int) -> Callable[[list[tuple[tuple[tuple[str, int], int], int]]], None]:
    @settings(
        max_examples=examples,
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(SEQUENCE)
    def check(writes: list[tuple[tuple[tuple[str, int], int], int]]) -> None:
        _write_then_recover(writes)

    return check  # type: ignore[no-any-return]


def test_the_fuzzed_devices_include_the_three_reproductions() -> None:
    assert ("M", 20) in BITS and ("D", 0) in WORDS and ("D", 8340) in WORDS


def test_reset_then_home_recovers_after_random_writes() -> None:
    _fuzz(6)()


@pytest.mark.slow
def test_reset_then_home_recovers_after_random_writes_long() -> None:
    _fuzz(150)()
