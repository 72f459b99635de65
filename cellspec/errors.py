"""The project's exception tree. Every error names what was wrong and where.

    PalletizerError
    ├── ConfigError        a cell description (TOML) key, value or rule; carries file and key
    ├── ProgramError       an IL program line; carries file, line, column and reason
    ├── DeviceError        a device name or address that does not exist on the FX3U
    ├── ParameterError     a drive or unit parameter out of its range
    ├── StateError         an event a device's state machine does not accept now
    └── UnreachableError   a point outside the robot's workspace or an axis's range (hmi)

Only the Modbus adapter (protocols/) turns these into Modbus exception codes.
"""

from __future__ import annotations


class PalletizerError(Exception):
    """Base of every error this project raises on purpose."""


class ConfigError(PalletizerError):
    """A cell description that breaks a rule: names the file, the key, the value and the rule."""

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None) -> None:
        where = ":".join(part for part in (file, key) if part)
        super().__init__(f"{where}: {message}" if where else message)
        self.file = file
        self.key = key


class ProgramError(PalletizerError):
    """An IL program the PLC refuses: names file, line (1-based), column (1-based), reason."""

    def __init__(self, reason: str, *, file: str, line: int, column: int) -> None:
        super().__init__(f"{file}:{line}:{column}: {reason}")
        self.file = file
        self.line = line
        self.column = column
        self.reason = reason


class DeviceError(PalletizerError):
    """A device name or index that does not exist, or a value a device cannot hold."""


class ParameterError(PalletizerError):
    """A drive or unit parameter outside its documented range."""


class StateError(PalletizerError):
    """An event that a device's state machine does not accept in its current state."""


class UnreachableError(PalletizerError):
    """A point the robot cannot reach; names the point and the limit it broke."""
