"""Line numbers for a TOML text, so a checker can name the line of a key it refuses."""

from __future__ import annotations

import re
from typing import Any


class TomlLines:
    """Where tables and keys sit in a TOML text (tomllib keeps no positions).

    Tables are addressed by path: ("scenario",) for [scenario], ("step", 2) for the third
    [[step]], ("step", 2, "expect", 0) for the first [[step.expect]] inside it."""

    _HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\s]+?)\s*\]\]?\s*(#.*)?$")

    def __init__(self, text: str) -> None:
        self.lines = text.splitlines()
        self.tables: dict[tuple[Any, ...], int] = {(): 0}
        counts: dict[tuple[Any, ...], int] = {}
        current: tuple[Any, ...] = ()
        for n, line in enumerate(self.lines):
            m = self._HEADER.match(line)
            if m is None:
                continue
            parts = [p.strip() for p in m.group(2).split(".")]
            if m.group(1) == "[[":
                parent = current[: 2 * (len(parts) - 1)] if len(parts) > 1 else ()
                key = (*parent, parts[-1])
                k = counts.get(key, 0)
                counts[key] = k + 1
                current = (*key, k)
            else:
                current = tuple(parts)
            self.tables[current] = n

    def table(self, path: tuple[Any, ...]) -> int | None:
        """The 1-based line of a table's header (None if there is no such table)."""
        n = self.tables.get(path)
        return None if n is None else n + 1

    def key(self, path: tuple[Any, ...], key: str) -> int | None:
        """The 1-based line of `key` in that table (its header line if the key is absent)."""
        start = self.tables.get(path)
        if start is None:
            return None
        pattern = re.compile(rf"^\s*\"?{re.escape(key)}\"?\s*=")
        for n in range(start + (1 if path else 0), len(self.lines)):
            if n != start and self._HEADER.match(self.lines[n]):
                break
            if pattern.match(self.lines[n]):
                return n + 1
        return start + 1 if path else None
