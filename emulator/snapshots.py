"""Restoring a snapshot as one step: all of it, or nothing.

A snapshot is plain data that may have been edited, truncated or written by another version;
a restore that fails half-way would leave a device mixed from two states. `restore_atomically`
keeps a snapshot of the current state, applies the new one, and on any failure puts the old
one back before raising StateError (which names the part that did not fit).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from cellspec.errors import StateError

Snapshot = dict[str, Any]


def restore_atomically(
    what: str, take: Callable[[], Snapshot], apply: Callable[[Snapshot], None], snap: Snapshot
) -> None:
    """apply(snap), or, if it raises, apply(take()) as taken before and raise StateError."""
    backup = take()
    try:
        apply(snap)
    except Exception as err:  # any malformed part: put every part back as it was
        apply(backup)
        if isinstance(err, StateError):
            raise StateError(f"{what}: {err}") from None
        raise StateError(f"{what}: malformed snapshot ({err!r})") from None
