"""The pallet pattern: the paper's eq. 1, generalised from 3 × 3 × 3 to rows × columns × layers.

Eq. 1 (paper section 1.2, integer division and modulo, n = 1, 2, ...):
    x_n = x_1 − {[(n−1) % 9] / 3}·l_x,   y_n = y_1 − [(n−1) % 3]·l_y,   z_n = z_1 + [(n−1) / 9]·l_z
so y is the fast index (3 = boxes along y = rows), x the next (9 = boxes per layer), z the slow
one. With R rows and C columns: row = (n−1) % R, column = ((n−1) % (R·C)) // R,
layer = (n−1) // (R·C). Box #1 is the taught corner with the largest x and y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cellspec.description import PalletPattern
from cellspec.errors import ConfigError

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class BoxSlot:
    """Where box `number` sits: 0-based row (y step), column (x step) and layer (z step)."""

    number: int
    row: int
    column: int
    layer: int


def slot_indices(pattern: PalletPattern, n: npt.ArrayLike) -> tuple[IntArray, IntArray, IntArray]:
    """(row, column, layer) of box numbers `n` (1-based, any shape), eq. 1's % and /."""
    k = np.asarray(n, dtype=np.int64) - 1
    if np.any(k < 0) or np.any(k >= pattern.count):
        raise ConfigError(
            f"box number outside 1..{pattern.count} (rows × columns × layers)", key="pallet"
        )
    per_layer = pattern.rows * pattern.columns
    return k % pattern.rows, (k % per_layer) // pattern.rows, k // per_layer


def box_slot(pattern: PalletPattern, n: int) -> BoxSlot:
    row, column, layer = slot_indices(pattern, n)
    return BoxSlot(number=n, row=int(row), column=int(column), layer=int(layer))


def box_offsets_mm(
    pattern: PalletPattern, n: npt.ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Eq. 1's offsets from box #1 (dx, dy, dz) in mm for box numbers `n`."""
    row, column, layer = slot_indices(pattern, n)
    return (
        np.asarray(-column * pattern.lx_mm, dtype=np.float64),
        np.asarray(-row * pattern.ly_mm, dtype=np.float64),
        np.asarray(layer * pattern.lz_mm, dtype=np.float64),
    )


def box_positions_mm(
    pattern: PalletPattern, first_mm: tuple[float, float, float], n: npt.ArrayLike | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Distance coordinates of boxes `n` (default: all, 1..count) from box #1's (eq. 1)."""
    numbers = np.arange(1, pattern.count + 1) if n is None else n
    dx, dy, dz = box_offsets_mm(pattern, numbers)
    return (first_mm[0] + dx, first_mm[1] + dy, first_mm[2] + dz)
