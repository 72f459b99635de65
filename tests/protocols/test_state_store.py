"""The latched-memory store: atomic, checksummed, refuses a damaged file and keeps it aside."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from emulator.cell import Cell
from protocols.state_store import FILE_NAME, StateStore, StateStoreError
from tests.helpers.cell import flag, homed_cell


def test_a_saved_memory_comes_back_as_after_a_power_cut(tmp_path: Path) -> None:
    cell = homed_cell()
    mem = cell.memory
    mem.d[500] = 7  # latched (D200-D7999)
    mem.d[10] = 5  # general: a power cut clears it
    mem.m[600] = 1  # latched (M500-M7679)
    mem.r[123] = 0xBEEF  # file registers: latched whole
    StateStore(tmp_path).save(mem.snapshot(), scans=cell.scans)

    fresh = Cell(cell.desc)
    assert StateStore(tmp_path).restore_into(fresh)
    assert fresh.memory.d[500] == 7 and fresh.memory.m[600] == 1
    assert fresh.memory.r[123] == 0xBEEF
    assert fresh.memory.d[10] == 0
    fresh.step(5)
    assert not flag(fresh, "st_homed"), "a restart needs homing, as a power cut does"


def test_no_file_is_a_first_start(tmp_path: Path) -> None:
    assert StateStore(tmp_path / "new").load() is None
    assert (tmp_path / "new").is_dir()


def _saved(tmp_path: Path) -> Path:
    cell = Cell()
    cell.memory.d[500] = 3
    StateStore(tmp_path).save(cell.memory.snapshot(), scans=0)
    return tmp_path / FILE_NAME


def _damage_a_value(path: Path) -> None:
    doc = json.loads(path.read_text())
    d = doc["body"]["memory"]["d"]
    i = 2 * 500 * 2  # hex digits of D500 (little-endian words)
    doc["body"]["memory"]["d"] = d[:i] + ("1" if d[i] != "1" else "2") + d[i + 1 :]
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize(
    ("damage", "words"),
    [
        (_damage_a_value, "checksum does not match"),
        (lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]), "not JSON"),
        (lambda p: p.write_text('{"format": "something else"}'), "format is not"),
        (
            lambda p: p.write_text(p.read_text().replace('"version": 1', '"version": 9')),
            "version 9, this emulator reads 1",
        ),
        (lambda p: p.write_bytes(b"\x00" * (5 << 20)), "larger than"),
    ],
)
def test_a_damaged_file_is_refused_and_kept_aside(tmp_path: Path, damage, words: str) -> None:  # type: ignore[no-untyped-def]
    path = _saved(tmp_path)
    damage(path)
    before = path.read_bytes()
    with pytest.raises(StateStoreError) as info:
        StateStore(tmp_path).load()
    message = str(info.value)
    assert words in message and str(path) in message and "nothing was loaded" in message
    assert not path.exists()
    aside = tmp_path / f"{FILE_NAME}.damaged-1"
    assert aside.read_bytes() == before, "the damaged file is kept as it was"


def test_a_snapshot_that_does_not_fit_the_cell_changes_nothing(tmp_path: Path) -> None:
    cell = Cell()
    snap = cell.memory.snapshot()
    snap["d"] = snap["d"][:-4]  # one word short
    StateStore(tmp_path).save(snap, scans=0)
    target = Cell()
    target.memory.d[500] = 9
    with pytest.raises(StateStoreError, match="does not fit this cell"):
        StateStore(tmp_path).restore_into(target)
    assert target.memory.d[500] == 9 and target.powered


def test_no_temporary_file_is_left_behind(tmp_path: Path) -> None:
    store = StateStore(tmp_path)
    for n in range(3):
        store.save(Cell().memory.snapshot(), scans=n)
    assert sorted(p.name for p in tmp_path.iterdir()) == [FILE_NAME]
    assert store.saves == 3
