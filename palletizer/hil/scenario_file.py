"""Scenario files (TOML): a cell, timed stimuli and expectations, checked key by key.

    [scenario]
    name = "blocked y axis"
    cell = "cell.toml"          # optional, relative to this file (default: the shipped cell)
    cell_extra = '''[start]     # optional TOML appended to the cell description
    x_mm = 1000.0'''
    max_s = 60.0                # virtual-time limit (default 60 s)
    tail_s = 0.2                # keep running after the last expectation (default 0.2 s)
    trace = ["freq:y", "enc:y"] # extra signals for --trace (see palletizer.hil.signals)

    [[step]]                    # steps fire in file order
    at_s = 0.0                  # at a virtual time, or:
    # after_s = 0.5             (after the previous step fired), or:
    # when = { flag = "st_homed" }   (a condition, checked after each scan), delay_s = 0.5
    command = "cmd_home"        # one action: command | move | write | fault (+ axis) | modbus
    [[step.expect]]
    flag = "st_homed"           # flag | alarm | alarm_bit | signal (+ value | above | below)
    within_s = 30               # within_s | within_ms | within_scans (default: the next scan)
    # stays = true              # must hold at every scan of the window instead

Every error names the file, the line, the key and the rule:
``blocked.toml:12: step[1].expect[0].within_ms: value -4 breaks the rule: must be > 0``.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cellspec.errors import PalletizerError
from palletizer.hil.conditions import Condition, ConditionError, condition
from palletizer.hil.faults import FAULTS
from palletizer.hil.signals import SignalError, parse_signals
from palletizer.hil.toml_lines import TomlLines
from protocols import contract, modbus_map

ACTIONS = ("command", "move", "write", "fault", "modbus")
_WINDOWS = ("within_s", "within_ms", "within_scans")
_COMMANDS = {e.name: e.name for e in contract.COMMANDS} | {
    e.name.removeprefix("cmd_"): e.name for e in contract.COMMANDS
}
_MODBUS_FUNCTIONS = (1, 2, 3, 4, 5, 6, 15, 16)


class ScenarioError(PalletizerError):
    """A scenario file that breaks a rule: file, line, key and rule in the message."""

    def __init__(self, message: str, *, file: str, line: int | None, key: str) -> None:
        where = f"{file}:{line}" if line is not None else file
        super().__init__(f"{where}: {key}: {message}" if key else f"{where}: {message}")
        self.file, self.line, self.key = file, line, key


@dataclass(frozen=True, slots=True)
class Expectation:
    condition: Condition
    window_ns: int | None  # None: in scans (window_scans)
    window_scans: int
    stays: bool
    line: int | None

    @property
    def text(self) -> str:
        when = "stays" if self.stays else "within"
        if self.window_ns is None:
            span = f"{self.window_scans} scan{'s' if self.window_scans != 1 else ''}"
        elif self.window_ns >= 1_000_000_000:
            span = f"{self.window_ns / 1e9:g} s"
        else:
            span = f"{self.window_ns / 1e6:g} ms"
        return f"{self.condition.text} {when} {span}"


@dataclass(frozen=True, slots=True)
class Step:
    index: int
    at_ns: int | None
    after_ns: int | None
    when: Condition | None
    delay_ns: int
    action: str | None  # one of ACTIONS, or None (expectations only)
    args: dict[str, Any]
    expects: tuple[Expectation, ...]
    line: int | None

    @property
    def text(self) -> str:
        if self.at_ns is not None:
            trigger = f"at {self.at_ns / 1e9:g} s"
        elif self.after_ns is not None:
            trigger = f"{self.after_ns / 1e9:g} s later"
        else:
            assert self.when is not None
            delay = f" + {self.delay_ns / 1e9:g} s" if self.delay_ns else ""
            trigger = f"when {self.when.text}{delay}"
        if self.action is None:
            return trigger
        a = self.args
        if self.action == "command":
            return f"{trigger}: {a['command']}"
        if self.action == "fault":
            return f"{trigger}: fault {a['fault']}" + (f" {a['axis']}" if "axis" in a else "")
        detail = (
            ", ".join(f"{k} = {v}" for k, v in a[self.action].items())
            if self.action in ("write", "modbus")
            else ", ".join(f"{k} = {v}" for k, v in a.items())
        )
        return f"{trigger}: {self.action} {detail}"


@dataclass(frozen=True, slots=True)
class Scenario:
    name: str
    file: str
    cell_file: Path | None
    cell_extra: str
    max_ns: int
    tail_ns: int
    trace: tuple[str, ...]
    steps: tuple[Step, ...] = field(default_factory=tuple)


class _Reader:
    """Reads one table of the scenario, naming file, line and key in every error."""

    def __init__(
        self, data: dict[str, Any], lines: TomlLines, file: str, path: tuple[Any, ...], label: str
    ) -> None:
        self.data, self.lines, self.file, self.path, self.label = data, lines, file, path, label
        self.seen: set[str] = set()

    def fail(self, key: str, rule: str, value: Any = None, *, show: bool = True) -> ScenarioError:
        line = self.lines.key(self.path, key) if key else self.lines.table(self.path)
        name = f"{self.label}.{key}" if self.label and key else self.label or key
        message = f"value {value!r} breaks the rule: {rule}" if show else rule
        return ScenarioError(message, file=self.file, line=line, key=name)

    def get(self, key: str, types: tuple[type, ...], rule: str, default: Any = None) -> Any:
        self.seen.add(key)
        if key not in self.data:
            return default
        value = self.data[key]
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            raise self.fail(key, rule, value)
        return value

    def seconds(self, key: str, *, default: float | None = None, scale: float = 1e9) -> int | None:
        value: float | None = self.get(key, (int, float), "a number ≥ 0", None)
        if value is None:
            return None if default is None else int(default * scale)
        if not value >= 0:
            raise self.fail(key, "a number ≥ 0", value)
        return round(value * scale)

    def finish(self) -> None:
        for key in self.data:
            if key not in self.seen:
                raise self.fail(key, "unknown key (a typo?)", show=False)


def load_scenario(path: Path | str) -> Scenario:
    """Read and check a scenario file; ScenarioError names file, line, key and rule."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(
            f"cannot read: {exc.strerror}", file=str(path), line=None, key=""
        ) from None
    return loads_scenario(text, file=str(path), base=path.parent)


def loads_scenario(text: str, *, file: str = "<scenario>", base: Path | None = None) -> Scenario:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise ScenarioError(
            f"not valid TOML: {exc}", file=file, line=int(m.group(1)) if m else None, key=""
        ) from None
    lines = TomlLines(text)
    top = _Reader(data, lines, file, (), "")
    head_data = top.get("scenario", (dict,), "a [scenario] table")
    if head_data is None:
        raise top.fail("scenario", "a [scenario] table with at least name = ...", show=False)
    steps_data = top.get("step", (list,), "[[step]] tables", [])
    top.finish()
    head = _Reader(head_data, lines, file, ("scenario",), "scenario")
    name = head.get("name", (str,), "a string")
    if not name:
        raise head.fail("name", "required: a non-empty string", name)
    cell = head.get("cell", (str,), "a path to a cell description TOML")
    cell_file = None
    if cell is not None:
        cell_file = (base or Path(".")) / cell
        if not cell_file.is_file():
            raise head.fail("cell", f"no such file ({cell_file})", cell)
    trace = head.get("trace", (list,), "a list of signal names", [])
    try:
        parse_signals([str(s) for s in trace]) if trace else None
    except SignalError as exc:
        raise head.fail("trace", str(exc), show=False) from None
    scenario = Scenario(
        name=name,
        file=file,
        cell_file=cell_file,
        cell_extra=head.get("cell_extra", (str,), "TOML text", ""),
        max_ns=head.seconds("max_s", default=60.0) or 0,
        tail_ns=head.seconds("tail_s", default=0.2) or 0,
        trace=tuple(str(s) for s in trace),
        steps=tuple(_step(s, i, lines, file) for i, s in enumerate(steps_data)),
    )
    head.finish()
    if scenario.max_ns <= 0:
        raise head.fail("max_s", "must be > 0", scenario.max_ns / 1e9)
    last_at = 0
    for step in scenario.steps:
        if step.at_ns is not None:
            if step.at_ns < last_at:
                r = _Reader({}, lines, file, ("step", step.index), f"step[{step.index}]")
                raise r.fail(
                    "at_s",
                    "steps fire in file order: at_s must not go back in time",
                    step.at_ns / 1e9,
                )
            last_at = step.at_ns
    return scenario


def _condition(r: _Reader, table: dict[str, Any], key: str) -> Condition:
    keys = ("flag", "alarm", "alarm_bit", "signal", "value", "above", "below")
    unknown = [k for k in table if k not in keys]
    if unknown:
        raise r.fail(
            key, f"unknown condition key {unknown[0]!r} (allowed: {', '.join(keys)})", show=False
        )
    try:
        return condition(**{k: table[k] for k in keys if k in table})
    except (ConditionError, TypeError) as exc:
        raise r.fail(key, str(exc), show=False) from None


def _step(data: Any, index: int, lines: TomlLines, file: str) -> Step:
    r = _Reader(data, lines, file, ("step", index), f"step[{index}]")
    at_ns = r.seconds("at_s")
    after_ns = r.seconds("after_s")
    when_table = r.get("when", (dict,), 'a condition table, e.g. { flag = "st_homed" }')
    when = _condition(r, when_table, "when") if when_table is not None else None
    triggers = [
        k for k, v in (("at_s", at_ns), ("after_s", after_ns), ("when", when)) if v is not None
    ]
    if len(triggers) != 1:
        raise r.fail(
            triggers[1] if triggers else "at_s",
            "a step has exactly one of at_s, after_s or when",
            show=False,
        )
    if "delay_s" in data and when is None:
        raise r.fail(
            "delay_s", "delay_s goes with when (at_s and after_s are times already)", show=False
        )
    delay_ns = r.seconds("delay_s", default=0.0) or 0
    present = [a for a in ACTIONS if a in data]
    if len(present) > 1:
        raise r.fail(
            present[1], f"one action per step (this one also has {present[0]})", show=False
        )
    action = present[0] if present else None
    args = _action(r, action) if action is not None else {}
    expects_data = r.get("expect", (list,), "[[step.expect]] tables", [])
    expects = tuple(
        _expect(_Reader(e, lines, file, ("step", index, "expect", k), f"step[{index}].expect[{k}]"))
        for k, e in enumerate(expects_data)
    )
    r.finish()
    return Step(index, at_ns, after_ns, when, delay_ns, action, args, expects, lines.table(r.path))


def _action(r: _Reader, action: str) -> dict[str, Any]:
    if action == "command":
        name = r.get("command", (str,), "a command name")
        if name not in _COMMANDS:
            raise r.fail("command", f"one of {', '.join(e.name for e in contract.COMMANDS)}", name)
        return {"command": _COMMANDS[name]}
    if action == "fault":
        name = r.get("fault", (str,), "a fault name")
        axis = r.get("axis", (str,), "x, y, z or w")
        fault = FAULTS.get(name)
        if fault is None:
            raise r.fail("fault", f"a fault of the table ({', '.join(FAULTS)})", name)
        if fault.takes_axis and axis not in ("x", "y", "z", "w"):
            raise r.fail("axis", f"fault {name} needs axis = x, y, z or w", axis)
        if not fault.takes_axis and axis is not None:
            raise r.fail("axis", f"fault {name} takes no axis", axis)
        return {"fault": name, "axis": axis} if axis else {"fault": name}
    if action == "move":
        move = r.get("move", (dict,), "{ target_pls = [x, y, z, w], freq_hz = [x, y, z, w] }")
        out = {}
        for key in ("target_pls", "freq_hz"):
            v = move.get(key)
            if not (isinstance(v, list) and len(v) == 4 and all(type(x) is int for x in v)):
                raise r.fail("move", f"move.{key}: four whole numbers, x y z w", v)
            out[key] = v
        if set(move) - set(out):
            raise r.fail("move", "move takes target_pls and freq_hz only", move)
        return out
    if action == "write":
        writes = r.get("write", (dict,), "a table device = value, e.g. { D100 = 5 }")
        for device, value in writes.items():
            try:
                (sig,) = parse_signals([device])
            except SignalError as exc:
                raise r.fail("write", str(exc), show=False) from None
            if sig.name[:1] not in "XYMSDR" or type(value) not in (int, bool):
                raise r.fail(
                    "write",
                    f"{device}: a device (X/Y/M/S bit, D/R word) and an integer or true/false",
                    value,
                )
        return {"write": dict(writes)}
    modbus = r.get("modbus", (dict,), "{ function = 3, address = 0, count = 1 } etc.")
    function = modbus.get("function")
    if function not in _MODBUS_FUNCTIONS:
        raise r.fail("modbus", f"modbus.function: one of {_MODBUS_FUNCTIONS}", function)
    allowed = {"function", "address", "device", "count", "value", "values", "expect_exception"}
    if set(modbus) - allowed:
        raise r.fail("modbus", f"modbus keys: {', '.join(sorted(allowed))}", modbus)
    modbus = dict(modbus)
    device = modbus.pop("device", None)
    if device is not None:  # docs/modbus.md: the device's address in the FX3U assignment
        try:
            bits = function in (1, 2, 5, 15)
            modbus["address"] = (
                modbus_map.bit_address(device) if bits else modbus_map.register_address(device)
            )
        except (PalletizerError, ValueError) as exc:
            raise r.fail("modbus", f"modbus.device: {exc}", device) from None
    if type(modbus.get("address")) is not int or not 0 <= modbus["address"] <= 0xFFFF:
        raise r.fail("modbus", "modbus.address: a whole number 0-65535", modbus.get("address"))
    return {"modbus": dict(modbus)}


def _expect(r: _Reader) -> Expectation:
    windows = [k for k in r.data if k in _WINDOWS]  # in file order: blame the second
    if len(windows) > 1:
        raise r.fail(windows[1], f"one window per expectation (also {windows[0]})", show=False)
    window_ns: int | None = None
    scans = 1
    if "within_s" in r.data:
        window_ns = r.seconds("within_s")
    elif "within_ms" in r.data:
        window_ns = r.seconds("within_ms", scale=1e6)
    elif "within_scans" in r.data:
        scans = r.get("within_scans", (int,), "a whole number of scans ≥ 1")
        if scans < 1:
            raise r.fail("within_scans", "a whole number of scans ≥ 1", scans)
    stays = r.get("stays", (bool,), "true or false", False)
    keys = ("flag", "alarm", "alarm_bit", "signal", "value", "above", "below")
    table = {k: r.data[k] for k in keys if k in r.data}
    r.seen.update(table)
    first = next(iter(table), "flag")
    cond = _condition(r, table, first)
    r.finish()
    return Expectation(cond, window_ns, scans, bool(stays), r.lines.table(r.path))
