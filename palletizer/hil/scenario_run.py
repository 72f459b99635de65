"""Run a scenario in virtual time: deterministic, scan by scan, and report per expectation.

Steps fire in file order, between two scans (where the Modbus face applies requests, so the
program sees a stimulus exactly as it would from an HMI; a `modbus` step is queued and
served at the END of the next scan, through the same PDU handler as the TCP server). An
expectation's window opens when its step fires; it is met at the first scan after that at
which its condition holds (`stays`: at the window's end, if it held at every scan). The run
stops when every step fired and every expectation is decided, plus `tail_s`, or at `max_s`.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from xml.etree import ElementTree as ET

from cellspec.devices import parse_device
from cellspec.loader import load_cell, loads_cell
from emulator.cell import Cell
from palletizer.hil.faults import apply_fault
from palletizer.hil.scenario_file import Expectation, Scenario, Step
from palletizer.hil.signals import parse_signals
from palletizer.hil.trace import Trace
from protocols import contract
from protocols.modbus_pdu import handle_pdu

DEFAULT_TRACE = (
    "flags",
    "freq:x",
    "freq:y",
    "freq:z",
    "freq:w",
    "enc:x",
    "enc:y",
    "enc:z",
    "enc:w",
)


@dataclass(slots=True)
class Outcome:
    """One expectation (or a step that never fired, or a Modbus reply check)."""

    step: int
    text: str
    passed: bool | None = None  # None while undecided
    started_ns: int = 0
    met_ns: int | None = None
    message: str = ""

    @property
    def took_s(self) -> float:
        return ((self.met_ns or self.started_ns) - self.started_ns) / 1e9


@dataclass(slots=True)
class ScenarioResult:
    scenario: Scenario
    outcomes: list[Outcome]
    trace: Trace
    end_ns: int
    log: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(o.passed for o in self.outcomes)

    def report(self) -> str:
        """Per expectation: PASS/FAIL, the time it was met (or why not)."""
        s = self.scenario
        lines = [f"scenario: {s.name} ({s.file})"]
        for step in s.steps:
            lines.append(f"  step {step.index}: {step.text}")
            for o in self.outcomes:
                if o.step != step.index:
                    continue
                if o.passed:
                    lines.append(
                        f"    PASS {o.text}: met at {o.met_ns / 1e9:.3f} s "  # type: ignore[operator]
                        f"(+{o.took_s * 1e3:.0f} ms)"
                    )
                else:
                    lines.append(f"    FAIL {o.text}: {o.message}")
        lines.extend(f"  log: {entry}" for entry in self.log)
        good = sum(1 for o in self.outcomes if o.passed)
        verdict = "PASSED" if self.passed else "FAILED"
        lines.append(
            f"{verdict}: {good} of {len(self.outcomes)} expectations met, "
            f"{self.end_ns / 1e9:.3f} s of virtual time"
        )
        return "\n".join(lines) + "\n"


def build_cell(scenario: Scenario) -> Cell:
    """The scenario's cell: its cell file (or the shipped one) plus cell_extra."""
    if scenario.cell_file is None and not scenario.cell_extra:
        return Cell(load_cell())
    if scenario.cell_file is not None:
        text, name = scenario.cell_file.read_text(encoding="utf-8"), str(scenario.cell_file)
    else:
        from importlib import resources

        text = resources.files("cellspec").joinpath("data", "cell.toml").read_text("utf-8")
        name = "cellspec/data/cell.toml"
    if scenario.cell_extra:
        text += "\n" + scenario.cell_extra + "\n"
        name += f" + cell_extra of {scenario.file}"
    return Cell(loads_cell(text, file=name))


def trace_signals(scenario: Scenario, extra: tuple[str, ...] = ()) -> list[str]:
    """What a scenario run records: every signal its conditions read, the default set, its
    own `trace` list and `extra`."""
    names: list[str] = ["st_alarm", "alarm_code"]
    for step in scenario.steps:
        if step.when is not None:
            names.append(step.when.signal)
        names.extend(e.condition.signal for e in step.expects)
    names.extend(DEFAULT_TRACE)
    names.extend(scenario.trace)
    names.extend(extra)
    return [s.name for s in parse_signals(names)]


def run_scenario(scenario: Scenario, *, extra_signals: tuple[str, ...] = ()) -> ScenarioResult:
    """Run `scenario` to its end; the result holds the outcomes and the whole trace."""
    cell = build_cell(scenario)
    trace = Trace(cell, trace_signals(scenario, extra_signals))
    trace.sample()
    runner = _Runner(scenario, cell, trace)
    runner.run()
    return ScenarioResult(scenario, runner.outcomes, trace, cell.now_ns, runner.log)


class _Runner:
    def __init__(self, scenario: Scenario, cell: Cell, trace: Trace) -> None:
        self.scenario, self.cell, self.trace = scenario, cell, trace
        self.outcomes: list[Outcome] = []
        self.active: list[tuple[Expectation, Outcome, int, int]] = []  # (exp, out, deadline, scans)
        self.log: list[str] = []
        self.armed_ns: int | None = None  # a `when` step's condition held: fire at this time
        self.last_fired_ns = 0
        self.end_calls: list[Callable[[], None]] = []

    def value(self, name: str) -> object:
        series = self.trace.changes[name]
        return series[-1][1] if series else None

    def run(self) -> None:
        cell, steps = self.cell, list(self.scenario.steps)
        cell.end_services.append(self._end_service)
        end_ns: int | None = None
        while cell.now_ns < self.scenario.max_ns:
            while steps and self._due(steps[0]):
                self._fire(steps.pop(0))
            if not steps and not self.active:
                end_ns = end_ns if end_ns is not None else cell.now_ns + self.scenario.tail_ns
                if cell.now_ns >= end_ns:
                    break
            cell.step(1)
            self.trace.sample()
            self._check()
        now = cell.now_ns
        for exp, out, _, _ in self.active:
            if exp.stays:
                out.passed, out.met_ns = True, now
            else:
                out.passed = False
                out.message = f"not met by the end of the run ({now / 1e9:.3f} s, max_s)"
        for step in steps:
            self.outcomes.append(
                Outcome(
                    step.index,
                    f"step fires ({step.text})",
                    False,
                    message=f"never fired by {now / 1e9:.3f} s",
                )
            )
        self.outcomes.sort(key=lambda o: o.step)

    def _due(self, step: Step) -> bool:
        now = self.cell.now_ns
        if step.at_ns is not None:
            return now >= step.at_ns
        if step.after_ns is not None:
            return now >= self.last_fired_ns + step.after_ns
        if (
            self.armed_ns is None
            and step.when is not None
            and step.when.holds(
                self.value(step.when.signal)  # type: ignore[arg-type]
            )
        ):
            self.armed_ns = now + step.delay_ns
        return self.armed_ns is not None and now >= self.armed_ns

    def _fire(self, step: Step) -> None:
        self.armed_ns = None
        now = self.last_fired_ns = self.cell.now_ns
        self._act(step)
        self.trace.resample()
        for exp in step.expects:
            out = Outcome(step.index, exp.text, started_ns=now)
            self.outcomes.append(out)
            deadline = now + (exp.window_ns if exp.window_ns is not None else 0)
            self.active.append(
                (exp, out, deadline, exp.window_scans if exp.window_ns is None else -1)
            )

    def _check(self) -> None:
        now = self.cell.now_ns
        still = []
        for exp, out, deadline, scans in self.active:
            holds = exp.condition.holds(self.value(exp.condition.signal))  # type: ignore[arg-type]
            left = scans - 1 if scans > 0 else scans
            over = (left == 0) if scans > 0 else now >= deadline
            if exp.stays and not holds:
                out.passed, out.met_ns = False, now
                out.message = f"broken at {now / 1e9:.3f} s; {self._seen(exp)}"
            elif not exp.stays and holds:
                out.passed, out.met_ns = True, now
            elif over:
                if exp.stays:
                    out.passed, out.met_ns = True, now
                else:
                    out.passed = False
                    out.message = f"not met by {now / 1e9:.3f} s; {self._seen(exp)}"
            else:
                still.append((exp, out, deadline, left))
        self.active = still

    def _seen(self, exp: Expectation) -> str:
        name = exp.condition.signal
        return f"{name} was {self.value(name)!r}"

    # ---- actions ----
    def _act(self, step: Step) -> None:
        cell, a = self.cell, step.args
        mem = cell.memory
        if step.action == "command":
            mem.m[contract.INDEX[a["command"]]] = 1
        elif step.action == "fault":
            apply_fault(cell, a["fault"], a.get("axis"))
        elif step.action == "move":
            for i in range(4):
                mem.set_s32("D", contract.INDEX["target_x"] + 2 * i, a["target_pls"][i])
                mem.set_s32("D", contract.INDEX["freq_x"] + 2 * i, a["freq_hz"][i])
            mem.m[contract.INDEX["cmd_move"]] = 1
        elif step.action == "write":
            for device, value in a["write"].items():
                _write(cell, device, value)
        elif step.action == "modbus":
            self._modbus(step, a["modbus"])

    def _modbus(self, step: Step, req: dict[str, object]) -> None:
        pdu = modbus_pdu(req)
        outcome = None
        if "expect_exception" in req:
            outcome = Outcome(
                step.index,
                f"Modbus reply exception {req['expect_exception']}",
                started_ns=self.cell.now_ns,
            )
            self.outcomes.append(outcome)
        cell = self.cell

        def serve() -> None:
            reply = handle_pdu(pdu, cell.memory, running=cell.running)
            self.log.append(f"{cell.now_ns / 1e9:.3f} s Modbus {pdu.hex()} -> {reply.hex()}")
            if outcome is not None:
                code = reply[1] if reply[0] & 0x80 else 0
                outcome.passed = code == req["expect_exception"]
                outcome.met_ns = cell.now_ns
                outcome.message = f"the reply was {reply.hex()} (exception {code})"

        self.end_calls.append(serve)

    def _end_service(self) -> None:
        """END of scan: serve the queued Modbus requests (one persistent service: a service
        that removed itself while the CPU iterates the list would make it skip the next)."""
        while self.end_calls:
            self.end_calls.pop(0)()


def _write(cell: Cell, device: str, value: int | bool) -> None:
    wide = device.endswith(":32")
    ref = parse_device(device[:-3] if wide else device)
    mem = cell.memory
    if ref.kind in ("D", "R"):
        if wide:
            mem.set_s32(ref.kind, ref.index, int(value))
        else:
            mem.set_word(ref.kind, ref.index, int(value))
    else:
        mem.set_bit(ref.kind, ref.index, bool(value))


def modbus_pdu(req: dict[str, object]) -> bytes:
    """The request PDU of a scenario's `modbus` table (function, address, count/value/values)."""
    fn = int(req["function"])  # type: ignore[call-overload]
    address = int(req["address"])  # type: ignore[call-overload]
    if fn in (1, 2, 3, 4):
        return struct.pack(">BHH", fn, address, int(req.get("count", 1)))  # type: ignore[call-overload]
    if fn == 5:
        return struct.pack(">BHH", fn, address, 0xFF00 if req.get("value") else 0)
    if fn == 6:
        return struct.pack(">BHH", fn, address, int(req.get("value", 0)) & 0xFFFF)  # type: ignore[call-overload]
    values = [int(v) for v in req.get("values", [])]  # type: ignore[attr-defined]
    if fn == 15:
        packed = bytearray((len(values) + 7) // 8)
        for i, v in enumerate(values):
            if v:
                packed[i // 8] |= 1 << (i % 8)
        return struct.pack(">BHHB", fn, address, len(values), len(packed)) + bytes(packed)
    body = b"".join(struct.pack(">H", v & 0xFFFF) for v in values)
    return struct.pack(">BHHB", fn, address, len(values), len(body)) + body


def junit_xml(results: list[ScenarioResult]) -> str:
    """JUnit XML: one testsuite per scenario, one testcase per expectation."""
    suites = ET.Element("testsuites")
    for r in results:
        failures = sum(1 for o in r.outcomes if not o.passed)
        suite = ET.SubElement(
            suites,
            "testsuite",
            name=r.scenario.name,
            tests=str(len(r.outcomes)),
            failures=str(failures),
            errors="0",
            time=f"{r.end_ns / 1e9:.3f}",
        )
        for o in r.outcomes:
            case = ET.SubElement(
                suite,
                "testcase",
                classname=r.scenario.file,
                name=f"step {o.step}: {o.text}",
                time=f"{o.took_s:.3f}",
            )
            if o.passed:
                ET.SubElement(case, "system-out").text = f"met at {(o.met_ns or 0) / 1e9:.3f} s"
            else:
                ET.SubElement(case, "failure", message=o.message).text = o.message
    ET.indent(suites)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(suites, encoding="unicode")
