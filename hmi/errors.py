"""The HMI's errors: everything it cannot carry on from. All are `HmiError`s (the command line
exits 1 on them), under the project's `PalletizerError`."""

from __future__ import annotations

from cellspec.errors import PalletizerError
from protocols import contract


class HmiError(PalletizerError):
    """Something the HMI cannot carry on from; the job stops."""


class ConnectionLostError(HmiError):
    """The link to the PLC failed; an in-flight command is not resent."""


class NoAnswerError(ConnectionLostError):
    """The connection stands but the PLC sent no reply in time: most often a unit id it does
    not answer (a Modbus TCP station stays silent for another unit's requests)."""

    def __init__(self, message: str, *, unit: int, address: str, timeout_s: float) -> None:
        super().__init__(message)
        self.unit, self.address, self.timeout_s = unit, address, timeout_s


class ModbusRefusedError(HmiError):
    """The PLC answered a request with a Modbus exception."""


class PlcAlarmError(HmiError):
    """The PLC reports an alarm (its own or a drive's)."""

    def __init__(self, code: int, while_doing: str) -> None:
        meanings = ", ".join(contract.describe_alarm(code)) or "unknown"
        super().__init__(f"PLC alarm while {while_doing}: D30 = 0x{code:04X} ({meanings})")
        self.code = code


class PlcRefusedError(PlcAlarmError):
    """The PLC took the command and refused it (a D30 refusal bit); nothing was stopped."""

    def __init__(self, code: int, while_doing: str) -> None:
        HmiError.__init__(
            self,
            f"PLC refused {while_doing}: D30 = 0x{code:04X} "
            f"({', '.join(contract.describe_alarm(code)) or 'unknown'})",
        )
        self.code = code


class LeaseHeldError(HmiError):
    """Another controller holds the PLC's controller lease (or took it over from us)."""

    def __init__(self, owner: int, age_s: float, *, lost: bool = False) -> None:
        what = "another controller took over" if lost else "another controller holds"
        super().__init__(
            f"{what} the PLC's lease: owner {owner} (an HMI's id is its process id), last "
            f"heartbeat {age_s:.1f} s ago; wait until it has finished (without a heartbeat a "
            f"lease expires after {contract.LEASE_TIMEOUT_S:g} s), or use --take-over"
        )
        self.owner, self.age_s = owner, age_s


class HmiTimeoutError(HmiError):
    """A command did not finish in time."""
