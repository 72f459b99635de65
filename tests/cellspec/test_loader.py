"""Loading the cell description: every rule names the key, the value and the rule."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

import pytest

from cellspec.errors import ConfigError
from cellspec.loader import load_cell, loads_cell, to_toml

DEFAULT_TEXT = resources.files("cellspec").joinpath("data", "cell.toml").read_text(encoding="utf-8")


def edited(section: str, key: str, value: str) -> str:
    """The default file with `key = value` replaced inside [section]."""
    head = f"[{section}]"
    start = DEFAULT_TEXT.index(head)
    end = DEFAULT_TEXT.find("\n[", start + 1)
    end = len(DEFAULT_TEXT) if end < 0 else end
    body, n = re.subn(rf"(?m)^{key} = [^\n#]*", f"{key} = {value}", DEFAULT_TEXT[start:end])
    assert n == 1, (section, key)
    return DEFAULT_TEXT[:start] + body + DEFAULT_TEXT[end:]


def error_of(text: str) -> str:
    with pytest.raises(ConfigError) as info:
        loads_cell(text, file="cell-under-test.toml")
    return str(info.value)


def test_default_file_loads() -> None:
    cell = load_cell()
    assert cell.axes.x.div_pls_per_mm == 500.0
    assert cell.pallet.count == 27
    assert load_cell(None) == cell


def test_load_from_a_path(tmp_path: Path) -> None:
    f = tmp_path / "mycell.toml"
    f.write_text(DEFAULT_TEXT, encoding="utf-8")
    assert load_cell(f).source == str(f)
    assert load_cell(str(f)).teach == load_cell().teach


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nope\.toml: cannot read"):
        load_cell(tmp_path / "nope.toml")


@pytest.mark.parametrize(
    ("text", "key", "value", "rule"),
    [
        # unknown keys: a typo in a section, an unknown section
        (DEFAULT_TEXT.replace("rxy_mm = 400.0", "rxy_mm = 400.0\nrxy_mn = 400.0"),
         "geometry.rxy_mn", "400.0", "unknown key; allowed here: r_mm, rx_mm, rxy_mm, rz_mm"),
        (DEFAULT_TEXT + "\n[griper]\nclose_time_ms = 3\n",
         "griper", "{'close_time_ms': 3}", "unknown key"),
        # bad types
        (edited("geometry", "r_mm", '"700"'), "geometry.r_mm", "'700'", "must be a number"),
        (edited("axes.x", "pulses_per_rev", "10000.0"), "axes.x.pulses_per_rev", "10000.0",
         "must be an integer"),
        (edited("pallet", "rows", "true"), "pallet.rows", "True", "must be an integer"),
        (edited("teach.start", "x_pls", "1.5"), "teach.start.x_pls", "1.5", "must be an integer"),
        ("motion = 3\n" + DEFAULT_TEXT.replace("[motion]", "[motionx]"), "motion", "3",
         "must be a table"),
        # out of range
        (edited("geometry", "r_mm", "-700.0"), "geometry.r_mm", "-700.0", "must be > 0.0"),
        (edited("geometry", "r_mm", "nan"), "geometry.r_mm", "nan", "must be finite"),
        (edited("axes.x", "pulses_per_rev", "500"), "axes.x.pulses_per_rev", "500",
         "must be ≥ 1000"),
        (edited("axes.y", "travel_max_deg", "120.0"), "axes.y.travel_max_deg", "120.0",
         "must be ≤ 90.0"),
        (edited("axes.z", "travel_max_deg", "-70.0"), "axes.z.travel_max_deg", "-70.0",
         "must be > travel_min_deg (-60.0)"),
        (edited("motion", "f_max_hz", "200000"), "motion.f_max_hz", "200000", "must be ≤ 100000"),
        (edited("motion", "f_min_hz", "5"), "motion.f_min_hz", "5", "must be ≥ 10"),
        (edited("teach.pick", "z_pls", "2000000"), "teach.pick.z_pls", "2000000",
         "must be ≤ 999999"),
        (edited("pallet", "lz_mm", "0"), "pallet.lz_mm", "0", "must be > 0.0"),
        # taught points must lie inside the axes' travel: −10 mm on x, 60° on z
        (edited("teach.start", "x_pls", "-5000"), "teach.start.x_pls", "-5000",
         "gives -10mm, outside the axis travel [0.0, 1000.0]mm"),
        (edited("teach.start", "z_pls", "133333"), "teach.start.z_pls", "133333",
         "outside the axis travel [-60.0, 45.0]°"),
        (edited("axes.x", "travel_min_mm", "-600.0"), "axes.x.travel_min_mm", "-600.0",
         "so the tool never reaches the waist axis"),
    ],
    ids=lambda v: v if isinstance(v, str) and len(v) < 40 else None,
)  # fmt: skip
def test_rule_messages(text: str, key: str, value: str, rule: str) -> None:
    message = error_of(text)
    assert message.startswith(f"cell-under-test.toml:{key}: ")
    assert f"value {value} " in message
    assert rule in message


def test_missing_key() -> None:
    text = DEFAULT_TEXT.replace("lz_mm = 250.0\n", "")
    assert (
        error_of(text)
        == "cell-under-test.toml:pallet.lz_mm: missing; the rule: this key is required"
    )


def test_not_toml() -> None:
    assert "not valid TOML" in error_of("[geometry\nr_mm = 1")


def test_a_config_file_may_hold_only_the_keys_it_changes(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text("[plc]\nscan_period_us = 500\n[pallet]\nlayers = 2\n", encoding="utf-8")
    mine, default = load_cell(path), load_cell()
    assert mine.pallet.layers == 2 and mine.pallet.rows == default.pallet.rows
    assert mine.geometry == default.geometry and mine.teach == default.teach
    assert mine.emulator_sections == {"plc": {"scan_period_us": 500}}
    assert mine.source == str(path)


def test_a_layered_file_still_names_its_own_file_key_and_rule(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text("[pallet]\nlayers = 0\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_cell(path)
    assert str(info.value).startswith(f"{path}:pallet.layers"), str(info.value)


def test_the_merged_document_prints_as_toml_that_loads_to_the_same_cell(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text("[geometry]\nr_mm = 710.0\n", encoding="utf-8")
    mine = load_cell(path)
    again = loads_cell(to_toml(mine.document), file="printed.toml")
    assert again.geometry.r_mm == 710.0
    assert (again.geometry, again.axes, again.teach, again.pallet) == (
        mine.geometry,
        mine.axes,
        mine.teach,
        mine.pallet,
    )


def test_an_unbounded_file_is_refused_without_reading_it_all() -> None:
    with pytest.raises(
        ConfigError, match=r"^/dev/zero: the cell description is larger than 1048576 bytes"
    ):
        load_cell("/dev/zero")
