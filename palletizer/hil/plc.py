"""The register contract in lockstep, without blocking: commands return at once, time moves
only when the test asks (`wait_for`, `run_for`, `step`).

A thin layer over `protocols.contract` and the cell's device memory: writes land between two
scans, where the Modbus face applies them at END, so the program sees what it would see from a
Modbus HMI. (The HMI's own `PlcClient` over an in-process link may replace this one; the method
names follow the contract's entry names so the swap is a re-base.)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

from emulator.cell import Cell
from palletizer.hil.trace import Trace
from protocols import contract


class Bench(Protocol):
    """What the driver needs of its bench (palletizer.hil.bench.Bench; a Protocol here, so the
    two modules do not import each other)."""

    cell: Cell
    trace: Trace

    def expect(self, **condition: Any) -> float: ...

    def step(self, scans: int = 1) -> None: ...

    def run_for(self, seconds: float) -> None: ...


Pulses4 = tuple[int, int, int, int]
_INDEX = contract.INDEX


class LockstepPlc:
    """The palletizer program's contract on a `Bench`'s cell: start_* commands, reads, waits."""

    def __init__(self, bench: Bench) -> None:
        self.bench = bench
        self.cell = bench.cell

    # ---- commands: set the bit and return (the program clears it when it takes it) ----
    def command(self, name: str) -> None:
        """Raise a command bit by its contract name (cmd_home ... cmd_stop)."""
        if name not in _INDEX or not name.startswith("cmd_"):
            names = ", ".join(e.name for e in contract.COMMANDS)
            raise ValueError(f"command {name!r}: not a contract command ({names})")
        self.cell.memory.m[_INDEX[name]] = 1
        self.bench.trace.resample()

    def start_home(self) -> None:
        self.command("cmd_home")

    def start_move(self, target_pls: Sequence[int], freqs_hz: Sequence[int]) -> None:
        """Targets D100-D107, frequencies D200-D207 (x y z w, 32-bit low word first), then
        cmd_move; returns at once."""
        if len(target_pls) != 4 or len(freqs_hz) != 4:
            raise ValueError("start_move takes four targets and four frequencies (x, y, z, w)")
        mem = self.cell.memory
        for i in range(4):
            mem.set_s32("D", _INDEX["target_x"] + 2 * i, int(target_pls[i]))
            mem.set_s32("D", _INDEX["freq_x"] + 2 * i, int(freqs_hz[i]))
        self.command("cmd_move")

    def start_grip(self) -> None:
        self.command("cmd_grip")

    def start_release(self) -> None:
        self.command("cmd_release")

    def reset(self) -> None:
        self.command("cmd_reset")

    def stop(self) -> None:
        self.command("cmd_stop")

    def estop(self) -> None:
        """The software e-stop (cmd_estop, held until reset)."""
        self.command("cmd_estop")

    # ---- blocking conveniences (they step virtual time) ----
    def home(self, *, within_s: float = 60.0) -> float:
        """Home and wait for st_homed; returns the virtual time (s) it was met."""
        self.start_home()
        return self.wait_for(flag="st_homed", within_s=within_s)

    def move(
        self, target_pls: Sequence[int], freqs_hz: Sequence[int], *, within_s: float = 60.0
    ) -> float:
        """Move and wait for st_move_done; returns the virtual time (s) it was met."""
        self.start_move(target_pls, freqs_hz)
        self.wait_for(flag="cmd_move", value=False, within_scans=2)
        return self.wait_for(flag="st_move_done", within_s=within_s)

    def wait_for(self, **condition: object) -> float:
        """Step until a condition holds (the keywords of `Bench.expect`); returns the time."""
        return self.bench.expect(**condition)

    def run_for(self, seconds: float) -> None:
        self.bench.run_for(seconds)

    def step(self, scans: int = 1) -> None:
        self.bench.step(scans)

    # ---- reading ----
    def flag(self, name: str) -> bool:
        return bool(self.cell.memory.m[_INDEX[name]])

    def positions(self) -> Pulses4:
        """D110-D117: the current values the program publishes (x, y, z, w)."""
        mem, first = self.cell.memory, _INDEX["position_x"]
        x, y, z, w = (mem.get_s32("D", first + 2 * i) for i in range(4))
        return (x, y, z, w)

    def alarm_code(self) -> int:
        return int(self.cell.memory.d[_INDEX["alarm_code"]])

    def alarms(self) -> list[str]:
        """The contract's texts of the alarm bits that are set."""
        return contract.describe_alarm(self.alarm_code())
