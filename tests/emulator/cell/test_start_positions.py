"""The helpers' starting positions (tests/helpers/cell.py) lie where their names say."""

from __future__ import annotations

import pytest

from tests.helpers.cell import AXES, QUICK, START, make_cell


# ---- checks of the helpers themselves: the starting cases are where they claim ----
@pytest.mark.parametrize("case", sorted(START))
def test_start_cases_put_each_axis_in_its_region(case: str) -> None:
    cell = make_cell(START[case])
    sw = cell.robot.switches()
    for axis in AXES:
        s = sw[axis]
        # the wrist's DOG is a half-travel cam over its whole - side, so "beyond" is on it
        if case == "on_dog" or (case == "beyond" and axis == "w"):
            assert (s.dog, s.limit_min, s.limit_max) == (True, False, False), axis
        elif case in ("front", "beyond"):
            assert (s.dog, s.limit_min, s.limit_max) == (False, False, False), axis
        else:  # far: past the switch on the side away from the origin
            assert (s.dog, s.limit_min, s.limit_max) == (False, False, True), axis
    x_mm = cell.drives["x"].position_enc / 4_194_304 * 20.0
    assert x_mm == pytest.approx(START[case]["x"], abs=1e-5)


def test_quick_start_is_in_front_of_every_dog() -> None:
    sw = make_cell(QUICK).robot.switches()
    assert not any(sw[a].dog or sw[a].limit_min or sw[a].limit_max for a in AXES)
