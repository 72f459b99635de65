"""The pytest plugin (entry point `pytest11: palletizer`, active once the package is
installed): fixtures for HIL tests against the virtual cell, a marker, and the trace of a
failed test attached to its report. See docs/testing.md.

Fixtures (one cell per test; they share it):
    cell            the in-process `emulator.cell.Cell`, lockstep (time moves only when stepped)
    plc             `LockstepPlc`: the register contract, non-blocking start_* + wait_for(...)
    expect          `Bench.expect`: expect(alarm="x drive alarm", within_scans=2)
    faults          the fault table: faults.apply("estop"), faults.at(0.5, "drive_block", "y")
    trace           the `Trace` being recorded (write_vcd / write_csv / plot_png)
    hil_bench       all of the above in one `Bench`
    emulator_server a `ServedCell`: the same cell description served on 127.0.0.1:<free port>
    cell_config     override it to choose the cell description (a path, TOML text or a
                    CellDescription); default: the marker's config, else the shipped cell

Marker:
    @pytest.mark.cell(config="my_cell.toml", scan_us=500, start={"x_mm": 1000.0},
                      homed=True, signals=["flags", "freq:x"], speed=1.0)
    (`homed`: start from the state just after homing, homed once per session and cell;
    `speed` is the emulator_server's pace: a factor, or None for free-running.)

A failed test that used the bench gets a report section "hil trace" (the last changes of the
recorded signals) and the trace files, `<hil-trace-dir>/<test>.vcd` and `.csv`, named in its
user_properties (so JUnit XML carries them). --hil-trace-dir sets the folder (default
.hil-traces).
"""

from __future__ import annotations

import copy
import dataclasses
import re
from collections.abc import Generator, Iterator
from pathlib import Path
from typing import Any

import pytest

from cellspec.description import CellDescription
from cellspec.loader import layered, load_cell, loads_cell
from emulator.cell import Cell
from palletizer.hil.bench import DEFAULT_SIGNALS, Bench, Faults
from palletizer.hil.plc import LockstepPlc
from palletizer.hil.served import ServedCell
from palletizer.hil.trace import Trace
from palletizer.hil.trace_files import write_csv, write_vcd
from protocols import contract

_BENCHES = pytest.StashKey[list[tuple[str, Trace]]]()
REPORT_WINDOW_NS = 2_000_000_000  # the report section shows the last 2 s


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("palletizer", "palletizer HIL plugin")
    group.addoption(
        "--hil-trace-dir",
        default=".hil-traces",
        help="where the traces of failed HIL tests are written (default .hil-traces)",
    )


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "cell(config=None, scan_us=None, start=None, homed=False, signals=None, speed=1.0): "
        "the virtual "
        "cell of this test (palletizer HIL plugin)",
    )


def _marker(request: pytest.FixtureRequest) -> dict[str, Any]:
    m = request.node.get_closest_marker("cell")
    if m is None:
        return {}
    allowed = {"config", "scan_us", "start", "signals", "speed", "homed"}
    unknown = set(m.kwargs) - allowed
    if unknown or m.args:
        raise pytest.UsageError(
            f"@pytest.mark.cell takes keywords {sorted(allowed)}; got {sorted(unknown) or m.args}"
        )
    return dict(m.kwargs)


def describe(
    config: object, *, scan_us: int | None = None, start: dict[str, float] | None = None
) -> CellDescription:
    """A cell description from a path, TOML text, a CellDescription or None (the shipped
    one), with the scan period and the power-on position replaced where given."""
    if config is None:
        desc = load_cell()
    elif isinstance(config, CellDescription):
        desc = config
    elif isinstance(config, Path) or (
        isinstance(config, str) and "\n" not in config and config.endswith(".toml")
    ):
        desc = load_cell(Path(config))
    elif isinstance(config, str):
        desc = loads_cell(config, file="<cell_config>")
    else:
        raise pytest.UsageError(f"cell config {config!r}: a path, TOML text or CellDescription")
    changes: dict[str, Any] = {}
    if scan_us is not None:
        changes["plc"] = {"scan_period_us": scan_us}
    if start is not None:
        changes["start"] = dict(start)
    if not changes:
        return desc
    # The emulator reads and validates its sections when the Cell is built (a bad value then
    # names the marker's key), so the marker's values are layered over them as TOML would be.
    sections = layered(desc.emulator_sections, changes)
    return dataclasses.replace(desc, emulator_sections=sections)


@pytest.fixture
def cell_config(request: pytest.FixtureRequest) -> object:
    """The cell description the fixtures build (override in a conftest or a test module)."""
    return _marker(request).get("config")


def _description(request: pytest.FixtureRequest, config: object) -> CellDescription:
    m = _marker(request)
    return describe(config, scan_us=m.get("scan_us"), start=m.get("start"))


_HOMED: dict[str, dict[str, Any]] = {}
HOMING_LIMIT_S = 120.0


def _homed_snapshot(desc: CellDescription) -> dict[str, Any]:
    """The cell of `desc` just after homing from its [start] position, once per session."""
    key = repr(desc)
    if key not in _HOMED:
        cell = Cell(desc)
        home, homed = contract.INDEX["cmd_home"], contract.INDEX["st_homed"]
        cell.memory.m[home] = 1
        cell.run_until(
            condition=lambda c: bool(c.memory.m[homed]) and not c.memory.m[home],
            time_ns=round(HOMING_LIMIT_S * 1e9),
        )
        if not cell.memory.m[homed]:
            raise pytest.UsageError(
                f"@pytest.mark.cell(homed=True): the cell did not home "
                f"within {HOMING_LIMIT_S:g} s from its [start] position"
            )
        _HOMED[key] = cell.snapshot()
    return _HOMED[key]


@pytest.fixture
def hil_bench(request: pytest.FixtureRequest, cell_config: object) -> Iterator[Bench]:
    """The cell, its trace, the contract driver and the fault table, for one test."""
    m = _marker(request)
    desc = _description(request, cell_config)
    cell = Cell(desc)
    if m.get("homed"):
        cell.restore(copy.deepcopy(_homed_snapshot(desc)))
    bench = Bench(cell, signals=m.get("signals") or DEFAULT_SIGNALS)
    request.node.stash.setdefault(_BENCHES, []).append(("", bench.trace))
    yield bench
    bench.close()


@pytest.fixture
def cell(hil_bench: Bench) -> Cell:
    return hil_bench.cell


@pytest.fixture
def plc(hil_bench: Bench) -> LockstepPlc:
    return hil_bench.plc


@pytest.fixture
def faults(hil_bench: Bench) -> Faults:
    return hil_bench.faults


@pytest.fixture
def expect(hil_bench: Bench) -> Any:
    return hil_bench.expect


@pytest.fixture
def trace(hil_bench: Bench) -> Trace:
    return hil_bench.trace


@pytest.fixture
def emulator_server(request: pytest.FixtureRequest, cell_config: object) -> Iterator[ServedCell]:
    """The cell served over Modbus TCP on 127.0.0.1 at a free port (srv.host, srv.port),
    paced at the marker's `speed` (default 1× real time; None: free-running)."""
    m = _marker(request)
    cell = Cell(_description(request, cell_config))
    served = ServedCell(cell, speed=m.get("speed", 1.0), signals=m.get("signals") or ("flags",))
    request.node.stash.setdefault(_BENCHES, []).append(("server", served.trace))
    with served:
        yield served


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, Any, None]:
    outcome = yield
    report: pytest.TestReport = outcome.get_result()
    traces = item.stash.get(_BENCHES, [])
    if report.when != "call" or not report.failed or not traces:
        return
    folder = Path(str(item.config.getoption("--hil-trace-dir")))
    if not folder.is_absolute():
        folder = Path(str(item.config.rootpath)) / folder
    folder.mkdir(parents=True, exist_ok=True)
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", item.nodeid)
    for tag, tr in traces:
        if not tr.times_ns:
            continue
        name = f"{stem}{'.' + tag if tag else ''}"
        vcd, csv = folder / f"{name}.vcd", folder / f"{name}.csv"
        write_vcd(tr, vcd, comment=item.nodeid)
        write_csv(tr, csv)
        for prop in (("hil_trace_vcd", str(vcd)), ("hil_trace_csv", str(csv))):
            report.user_properties.append(prop)
            item.user_properties.append(prop)  # JUnit XML reads them from the item
        text = tr.recent(list(tr.changes), window_ns=REPORT_WINDOW_NS, limit=8)
        report.sections.append(
            (f"hil trace{' ' + tag if tag else ''}", f"{text}\nfiles: {vcd}\n       {csv}")
        )
