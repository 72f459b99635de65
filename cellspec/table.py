"""A strict reader of one TOML table, shared by every section of the cell description.

Every read names the key, value and rule on failure, and `finish()` rejects the keys nobody
read (typos must not pass silently). Messages have one shape:
``file:section.key: value V breaks the rule: R``.
"""

from __future__ import annotations

import builtins
import math
from collections.abc import Mapping

from cellspec.errors import ConfigError


class Table:
    """A strict reader of one TOML table: every read names the key, value and rule on failure,
    and `finish()` rejects the keys nobody read (typos must not pass silently)."""

    __slots__ = ("_data", "_file", "_prefix", "_seen")

    def __init__(
        self, data: Mapping[builtins.str, object], *, file: builtins.str, prefix: builtins.str
    ) -> None:
        self._data = data
        self._file = file
        self._prefix = prefix
        self._seen: set[builtins.str] = set()

    def error(self, key: builtins.str, value: object, rule: builtins.str) -> ConfigError:
        """The error for `key` (relative to this table) holding `value` against `rule`."""
        return ConfigError(
            f"value {value!r} breaks the rule: {rule}", file=self._file, key=self._prefix + key
        )

    def rule(self, key: builtins.str, value: object, ok: builtins.bool, rule: builtins.str) -> None:
        """Raise the standard error unless `ok` (for rules that tie several keys)."""
        if not ok:
            raise self.error(key, value, rule)

    def has(self, key: builtins.str) -> builtins.bool:
        return key in self._data

    def raw(self) -> Mapping[builtins.str, object]:
        """The table's keys and values as parsed (for tables whose keys are names)."""
        return self._data

    def _get(self, key: builtins.str) -> object:
        self._seen.add(key)
        if key not in self._data:
            raise ConfigError(
                "missing; the rule: this key is required", file=self._file, key=self._prefix + key
            )
        return self._data[key]

    def float(
        self,
        key: builtins.str,
        *,
        gt: builtins.float | None = None,
        ge: builtins.float | None = None,
        le: builtins.float | None = None,
    ) -> builtins.float:
        """A finite number (TOML integer or float) within the given bounds."""
        value = self._get(key)
        if isinstance(value, bool) or not isinstance(value, builtins.int | builtins.float):
            raise self.error(key, value, "must be a number")
        number = builtins.float(value)
        self.rule(key, value, math.isfinite(number), "must be finite")
        if gt is not None:
            self.rule(key, value, number > gt, f"must be > {gt}")
        if ge is not None:
            self.rule(key, value, number >= ge, f"must be ≥ {ge}")
        if le is not None:
            self.rule(key, value, number <= le, f"must be ≤ {le}")
        return number

    def int(
        self, key: builtins.str, *, ge: builtins.int | None = None, le: builtins.int | None = None
    ) -> builtins.int:
        """A TOML integer (not a float, not a bool) within the given bounds."""
        value = self._get(key)
        if isinstance(value, bool) or not isinstance(value, builtins.int):
            raise self.error(key, value, "must be an integer")
        if ge is not None:
            self.rule(key, value, value >= ge, f"must be ≥ {ge}")
        if le is not None:
            self.rule(key, value, value <= le, f"must be ≤ {le}")
        return value

    def bool(self, key: builtins.str) -> builtins.bool:
        value = self._get(key)
        if not isinstance(value, builtins.bool):
            raise self.error(key, value, "must be true or false")
        return value

    def str(
        self, key: builtins.str, *, choices: tuple[builtins.str, ...] | None = None
    ) -> builtins.str:
        value = self._get(key)
        if not isinstance(value, builtins.str):
            raise self.error(key, value, "must be a string")
        if choices is not None:
            self.rule(key, value, value in choices, f"must be one of {', '.join(choices)}")
        return value

    def table(self, key: builtins.str) -> Table:
        """A sub-table ([section.key] or an inline table)."""
        value = self._get(key)
        if not isinstance(value, Mapping):
            raise self.error(key, value, "must be a table")
        return Table(value, file=self._file, prefix=f"{self._prefix}{key}.")

    def finish(self, *, also_allowed: tuple[builtins.str, ...] = ()) -> None:
        """Reject every key of this table that no reader asked for (`also_allowed` names
        optional keys that may be absent, for the message)."""
        unknown = sorted(k for k in self._data if k not in self._seen)
        if unknown:
            allowed = ", ".join(sorted(self._seen | set(also_allowed))) or "(none)"
            raise self.error(
                unknown[0], self._data[unknown[0]], f"unknown key; allowed here: {allowed}"
            )
