"""Which key of a cell file makes a planned point unreachable.

A point the plan cannot reach is computed from many keys (geometry, taught points, pallet,
path heights), so the kinematics can only say which point and which limit. The shipped
defaults plan every box, so a failure comes from the keys a file changes: `blame` restores
them one at a time and returns those whose default alone makes the plan succeed.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from cellspec.description import CellDescription
from cellspec.errors import PalletizerError
from cellspec.loader import load_cell, loads_cell, to_toml

_MISSING = object()


def _leaves(doc: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    for key, value in doc.items():
        if isinstance(value, Mapping):
            yield from _leaves(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def _get(doc: Mapping[str, Any], dotted: str) -> Any:
    node: Any = doc
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return _MISSING
        node = node[part]
    return node


def _with_default(doc: Mapping[str, Any], dotted: str, default: Any) -> dict[str, Any]:
    out = copy.deepcopy(dict(doc))
    *parents, last = dotted.split(".")
    node = out
    for part in parents:
        node = node[part]
    if default is _MISSING:
        del node[last]
    else:
        node[last] = default
    return out


def short(value: Any) -> str:
    """A value as a message shows it: a float in at most 6 significant digits."""
    return f"{value:.6g}" if isinstance(value, float) else repr(value)


def blame(cell: CellDescription, plans: Callable[[CellDescription], object]) -> list[str]:
    """The changed keys, as "key = value (default D)", whose default alone lets `plans(cell)`
    succeed; empty if no single key does (or the cell is the default one)."""
    defaults = load_cell(None).document
    found = []
    for key, value in _leaves(cell.document):
        default = _get(defaults, key)
        if default == value:
            continue
        try:
            plans(loads_cell(to_toml(_with_default(cell.document, key, default)), file=cell.source))
        except PalletizerError:
            continue
        was = "absent" if default is _MISSING else short(default)
        found.append(f"{key} = {short(value)} (default {was})")
    return found
