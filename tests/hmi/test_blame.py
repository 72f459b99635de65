"""A config value that makes a planned point unreachable is named by its key (issue 13 item 11),
and no message prints a 300-digit number."""

from __future__ import annotations

import re

import pytest

from cellspec.errors import UnreachableError
from cellspec.loader import loads_cell
from hmi.plan import plan_job


def plan_error(text: str) -> str:
    with pytest.raises(UnreachableError) as caught:
        plan_job(loads_cell(text, file="mine.toml", over_defaults=True))
    return str(caught.value)


def test_a_huge_arm_names_geometry_r_mm_and_prints_short_numbers() -> None:
    msg = plan_error("[geometry]\nr_mm = 1e308\n")
    assert msg.startswith("mine.toml: geometry.r_mm = 1e+308 (default 700) makes a point")
    assert not re.search(r"\d{20}", msg)  # no 300-digit pulse count


def test_a_wide_box_names_pallet_lx_mm() -> None:
    msg = plan_error("[pallet]\nlx_mm = 3000\n")
    assert "pallet.lx_mm = 3000 (default 300)" in msg
    assert "point Q2" in msg  # the kinematics' own words still follow


def test_only_the_key_that_did_it_is_named() -> None:
    msg = plan_error("[pallet]\nlx_mm = 3000\nly_mm = 301.0\n[path]\n")
    assert "pallet.lx_mm = 3000" in msg
    assert "ly_mm" not in msg  # changed too, but 301 mm leaves every point reachable
