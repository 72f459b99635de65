"""Traces: values and times recorded from the cell, written as VCD / CSV / PNG and read back.

Expected values come from the move the test commands (an x move of 20,000 pulses at 10 kHz
from the homed origin: D8340 ends at 20,000, 20,000 pulses leave Y000, the plateau is 10 kHz)
and from times the test itself observes on the cell while stepping it.
"""

from __future__ import annotations

import csv
import itertools
from pathlib import Path

import pytest

from palletizer.hil import SignalError, Trace, parse_signals
from palletizer.hil.trace_files import plot_png, read_vcd, write_csv, write_vcd
from tests.helpers.cell import flag, homed_cell, move_finished, set_move

DISTANCE_PLS = 20_000
SPEED_HZ = 10_000
SIGNALS = ["st_move_done", "st_moving", "freq:x", "pulses:x", "D8340:32", "inp:x", "Y010"]


def traced_move() -> tuple[Trace, int]:
    """A traced x move; returns the trace and the time st_move_done was seen to rise."""
    cell = homed_cell()
    trace = Trace(cell, SIGNALS)
    trace.sample()
    set_move(cell, (DISTANCE_PLS, 0, 0, 0), (SPEED_HZ, 0, 0, 0))
    done_at = None
    for _ in range(5_000):
        trace.step(1)
        if done_at is None and flag(cell, "st_move_done"):
            done_at = cell.now_ns
        if move_finished(cell):
            break
    assert done_at is not None
    trace.step(50)  # some quiet scans after the move
    return trace, done_at


@pytest.fixture(scope="module")
def move_trace() -> tuple[Trace, int]:
    return traced_move()


def test_trace_counts_every_pulse_and_the_plateau_frequency(move_trace: tuple[Trace, int]) -> None:
    trace, _ = move_trace
    assert sum(b.pulses for b in trace.bursts["pulses:x"]) == DISTANCE_PLS
    freqs = [v for _, v in trace.changes["freq:x"]]
    assert max(freqs) == pytest.approx(SPEED_HZ)
    assert trace.changes["freq:x"][-1][1] == 0.0
    assert trace.changes["D8340:32"][-1][1] == DISTANCE_PLS


def test_vcd_read_back_has_the_values_at_their_times(
    move_trace: tuple[Trace, int], tmp_path: Path
) -> None:
    trace, done_at = move_trace
    path = tmp_path / "move.vcd"
    write_vcd(trace, path)
    dump = read_vcd(path)
    assert set(dump) >= {"st_move_done", "freq_x", "pulses_x", "pulse_train_x", "D8340_32"}
    # st_move_done rises last exactly when the test saw it on the cell
    rises = [t for t, v in dump["st_move_done"] if v]
    assert rises[-1] == done_at
    assert dump["D8340_32"][-1][1] == DISTANCE_PLS
    assert max(v for _, v in dump["freq_x"]) == pytest.approx(SPEED_HZ)
    # the drawn pulse train has one rising edge per pulse, all inside the move
    edges = [t for t, v in dump["pulse_train_x"] if v]
    assert len(edges) == DISTANCE_PLS
    assert trace.start_ns <= edges[0] and edges[-1] < done_at
    # a 10 kHz plateau: 100 µs between rising edges in the middle of the move
    mid = len(edges) // 2
    assert edges[mid + 1] - edges[mid] == 100_000
    # timestamps are integer ns on the cell's clock: every change of a scan-level signal
    # falls on a scan boundary (1 ms)
    assert all(t % 1_000_000 == 0 for t, _ in dump["freq_x"])


def test_vcd_keeps_negative_integers(tmp_path: Path) -> None:
    cell = homed_cell()
    trace = Trace(cell, ["D8340:32"])
    trace.sample()
    set_move(cell, (-1_500, 0, 0, 0), (SPEED_HZ, 0, 0, 0))
    trace.step(600)
    write_vcd(trace, tmp_path / "neg.vcd")
    assert read_vcd(tmp_path / "neg.vcd")["D8340_32"][-1][1] == -1_500


def test_csv_has_one_row_per_scan_with_units(move_trace: tuple[Trace, int], tmp_path: Path) -> None:
    trace, done_at = move_trace
    write_csv(trace, tmp_path / "move.csv")
    with open(tmp_path / "move.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0][:4] == ["time_s", "st_move_done", "st_moving", "freq:x [Hz]"]
    assert len(rows) - 1 == len(trace.times_ns)
    times = [float(r[0]) for r in rows[1:]]
    assert all(round((b - a) * 1e9) == 1_000_000 for a, b in itertools.pairwise(times))
    row = next(r for r in rows[1:] if round(float(r[0]) * 1e9) == done_at)
    assert row[1] == "1" and row[2] == "0"


def test_png_plot_is_written(move_trace: tuple[Trace, int], tmp_path: Path) -> None:
    trace, _ = move_trace
    plot_png(trace, tmp_path / "move.png", title="x move")
    data = (tmp_path / "move.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_attached_trace_samples_every_scan_whoever_steps() -> None:
    cell = homed_cell()
    trace = Trace(cell, ["st_moving"])
    trace.attach()
    cell.step(25)
    trace.detach()
    cell.step(5)
    assert len(trace.times_ns) == 25
    assert trace.times_ns[1] - trace.times_ns[0] == cell.scan_period_ns


@pytest.mark.parametrize(
    ("name", "fragment"),
    [
        ("X018", "octal"),
        ("freq:q", "axis 'q'"),
        ("speed:x", "unknown per-axis kind"),
        ("M100:32", "word devices"),
        ("banana", "not a device"),
    ],
)
def test_bad_signal_names_are_refused_by_name(name: str, fragment: str) -> None:
    with pytest.raises(SignalError, match=fragment) as info:
        parse_signals([name])
    assert repr(name) in str(info.value)


def test_groups_expand() -> None:
    names = [s.name for s in parse_signals(["axes", "tool"])]
    assert names[:3] == ["enc:x", "freq:x", "droop:x"]
    assert names[-3:] == ["tool_x_mm", "tool_y_mm", "tool_z_mm"]
