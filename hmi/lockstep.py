"""Drive a `Cell` through the register contract from Python, in lockstep (no sockets).

Writes go into device memory between two scans, which is where the Modbus face applies them
(END of scan), so a program sees exactly what it would see from a Modbus HMI. Used by the
tests and the free-running benchmark; the HMI proper (hmi/) does the same over Modbus TCP.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cellspec.errors import PalletizerError
from emulator.cell import Cell
from protocols import contract

Pulses4 = tuple[int, int, int, int]


class LockstepError(PalletizerError):
    """The cell did not do what the contract promises (alarm, time-out, wrong arrival)."""


_INDEX = contract.INDEX


@dataclass
class LockstepDriver:
    cell: Cell
    max_wait_s: float = 600.0

    # ---- reading ----
    def flag(self, name: str) -> bool:
        return bool(self.cell.memory.m[_INDEX[name]])

    def positions(self) -> Pulses4:
        mem = self.cell.memory
        first = _INDEX["position_x"]
        return tuple(mem.get_s32("D", first + 2 * i) for i in range(4))  # type: ignore[return-value]

    def alarm_code(self) -> int:
        return int(self.cell.memory.d[_INDEX["alarm_code"]])

    # ---- waiting ----
    def wait(
        self,
        done: Callable[[], bool],
        what: str,
        *,
        at_least_scans: int = 0,
        alarm_ok: bool = False,
        command: str | None = None,
    ) -> int:
        """Step until done() (checked after each scan; first `at_least_scans` scans in one go).
        Raises LockstepError on an alarm (once `command`, if given, has been taken: an alarm
        that was on before it may be one the command clears) or after max_wait_s."""
        cell = self.cell
        if at_least_scans > 0:
            cell.step(at_least_scans)
        limit = cell.now_ns + int(self.max_wait_s * 1e9)
        m = cell.memory.m
        alarm = _INDEX["st_alarm"]
        n = at_least_scans
        while not done():
            pending = command is not None and m[_INDEX[command]]
            if m[alarm] and not alarm_ok and not pending:  # an alarm once the PLC took it
                codes = ", ".join(contract.describe_alarm(self.alarm_code()))
                raise LockstepError(f"alarm while {what}: {codes}")
            if cell.now_ns > limit:
                raise LockstepError(f"{what}: not done after {self.max_wait_s} s")
            cell.step(1)
            n += 1
        return n

    def command(self, name: str) -> None:
        self.cell.memory.m[_INDEX[name]] = 1

    # ---- the contract ----
    def _do(
        self, command: str, done: Callable[[], bool], what: str, *, at_least_scans: int = 0
    ) -> None:
        """Raise `command`, then step until the PLC has taken it and `done()` holds."""
        self.command(command)
        self.wait(
            lambda: not self.flag(command) and done(),
            what,
            at_least_scans=at_least_scans,
            command=command,
        )

    def home(self) -> None:
        self._do("cmd_home", lambda: self.flag("st_homed"), "homing")

    def move(self, target: Pulses4, freqs_hz: Pulses4, *, expected_s: float = 0.0) -> None:
        mem = self.cell.memory
        for i in range(4):
            mem.set_s32("D", _INDEX["target_x"] + 2 * i, target[i])
            mem.set_s32("D", _INDEX["freq_x"] + 2 * i, freqs_hz[i])
        # skip most of a move whose length is known (a free-running driver, not a shortcut:
        # the scans run all the same, only the per-scan check is left out)
        skip = int(expected_s * 0.9 * 1e9) // self.cell.scan_period_ns
        self._do(
            "cmd_move",
            lambda: self.flag("st_move_done") and not self.flag("st_moving"),
            f"move to {target}",
            at_least_scans=skip,
        )
        if self.positions() != target:
            raise LockstepError(f"move to {target} ended at {self.positions()}")

    def grip(self) -> None:
        self._do("cmd_grip", lambda: self.flag("st_gripped"), "grip")

    def release(self) -> None:
        self._do("cmd_release", lambda: not self.flag("st_gripped"), "release")

    def reset(self) -> None:
        self.command("cmd_reset")
        self.wait(
            lambda: not self.flag("cmd_reset") and not self.flag("st_alarm"),
            "reset",
            alarm_ok=True,
        )
