"""Eq. 1 and its generalisation: the paper's Fig. 3 numbering, exactly."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cellspec.description import PalletPattern
from cellspec.errors import ConfigError
from hmi.pallet import box_positions_mm, box_slot

FIG3 = PalletPattern(rows=3, columns=3, layers=3, lx_mm=300.0, ly_mm=300.0, lz_mm=250.0)
# Paper Fig. 3, a plan view per layer (x grows to the right, y upwards; box 1 is the corner
# with the largest x and y).
FIG3_TABLE = {
    0: [[7, 4, 1], [8, 5, 2], [9, 6, 3]],
    1: [[16, 13, 10], [17, 14, 11], [18, 15, 12]],
    2: [[25, 22, 19], [26, 23, 20], [27, 24, 21]],
}


def test_fig3_numbering_from_the_positions() -> None:
    xs, ys, zs = box_positions_mm(FIG3, (1000.0, 300.0, -600.0))
    for layer, table in FIG3_TABLE.items():
        z = -600.0 + layer * 250.0
        in_layer = [n for n in range(1, 28) if zs[n - 1] == z]
        # Lay the layer out as seen from above: rows top (largest y) to bottom, columns
        # left (smallest x) to right.
        y_levels = sorted({ys[n - 1] for n in in_layer}, reverse=True)
        x_levels = sorted({xs[n - 1] for n in in_layer})
        grid = [[next(n for n in in_layer if ys[n - 1] == y and xs[n - 1] == x) for x in x_levels]
                for y in y_levels]  # fmt: skip
        assert grid == table


def test_eq1_as_printed() -> None:
    x1, y1, z1 = 1000.0, 300.0, -600.0
    xs, ys, zs = box_positions_mm(FIG3, (x1, y1, z1))
    for n in range(1, 28):
        # the paper's eq. 1, transcribed: integer division and modulo
        assert xs[n - 1] == x1 - (((n - 1) % 9) // 3) * 300.0
        assert ys[n - 1] == y1 - ((n - 1) % 3) * 300.0
        assert zs[n - 1] == z1 + ((n - 1) // 9) * 250.0


@given(st.integers(1, 5), st.integers(1, 5), st.integers(1, 4))
def test_generalised_pattern_fills_every_slot_once(rows: int, columns: int, layers: int) -> None:
    pattern = PalletPattern(rows, columns, layers, 100.0, 200.0, 50.0)
    slots = [box_slot(pattern, n) for n in range(1, pattern.count + 1)]
    assert {(s.row, s.column, s.layer) for s in slots} == {
        (r, c, k) for r in range(rows) for c in range(columns) for k in range(layers)
    }
    # y is the fast index, then x, then the layer (the order of eq. 1)
    assert [(s.layer, s.column, s.row) for s in slots] == sorted(
        (s.layer, s.column, s.row) for s in slots
    )


def test_box_number_out_of_range() -> None:
    with pytest.raises(ConfigError, match=r"1\.\.27"):
        box_slot(FIG3, 28)
    with pytest.raises(ConfigError):
        box_slot(FIG3, 0)
