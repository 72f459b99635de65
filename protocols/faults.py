"""The faults the outside world can inject, declared once: topic, payload, effect, how it shows.

One table (`FAULTS`) serves the MQTT fault channel (protocols/mqtt.py), the `palletizer fault`
command and the docs: `python -m protocols.faults` prints the table of docs/services.md, and a
test checks the page holds exactly that. A command arrives on
`palletizer/<cell>/fault/<path>` with a JSON object as payload and is answered on
`palletizer/<cell>/reply/fault/<path>`. Parsing here is pure (topic and bytes in, a
`FaultCommand` or a `FaultError` naming what was wrong out); whoever hosts the devices
applies the command through the `FaultTarget` protocol. Nothing here loads the emulator.
"""

from __future__ import annotations

import enum
import json
import re
from collections.abc import Collection
from dataclasses import dataclass
from typing import Any, Protocol

from cellspec.errors import PalletizerError

AXES = ("x", "y", "z", "w")
PLC, MECHANICS = "plc", "mechanics"
DEVICES = (PLC, *AXES, MECHANICS)  # what owns a fault: the plc, a drive, the mechanics
SWITCHES = tuple(f"{a}_{s}" for a in AXES for s in ("dog", "limit_min", "limit_max"))
DEFAULT_ALARM = 0x10  # AL.10 undervoltage: a plain alarm RES clears (R: any code may be given)

DOC_BEGIN = "<!-- BEGIN GENERATED: python -m protocols.faults -->"
DOC_END = "<!-- END GENERATED -->"


class FaultError(PalletizerError):
    """A fault command that cannot be taken: unknown topic, bad payload, refused by the cell."""


class FaultKind(enum.Enum):
    DRIVE_BLOCK = "drive/<axis>/block"
    DRIVE_ALARM = "drive/<axis>/alarm"
    SWITCH_STUCK = "switch/<switch>/stuck"
    ENCODER_ERROR = "encoder/<axis>/error"
    POWER = "power"
    ESTOP = "estop"
    PULSES_LOST = "pulse/<axis>/lost"


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """One row of the fault table: the command topic under palletizer/<cell>/fault/, its JSON
    payload (keys, types, default), what the cell does and what a client sees of it."""

    kind: FaultKind
    payload: str
    effect: str
    visible_as: str
    cli: str

    @property
    def topic(self) -> str:
        return f"fault/{self.kind.value}"


FAULTS: tuple[FaultSpec, ...] = (
    FaultSpec(
        FaultKind.DRIVE_BLOCK,
        '`{"on": true}` (default) / `{"on": false}`',
        "locks the motor shaft (a crash into a hard stop); off frees it",
        "a moving axis: droop grows to AL.52, ALM off, D30 drive bit, the axes stop",
        "`palletizer fault drive x block [--off]`",
    ),
    FaultSpec(
        FaultKind.DRIVE_ALARM,
        '`{"code": "AL.10"}` (hex code, default AL.10)',
        "the drive trips with that alarm now (servo off, motor coasts)",
        "ALM off, RD off, D30 drive bit; `hmi reset` clears it",
        "`palletizer fault drive x alarm [--code AL.10]`",
    ),
    FaultSpec(
        FaultKind.SWITCH_STUCK,
        '`{"level": true}` actuated / `false` released / `null` frees it',
        "holds the switch (x_dog, x_limit_min, x_limit_max, ... w_limit_max) at a level",
        "the X input (and the drive's LSP/LSN for a limit) stays put: a limit gives D30 "
        "bit 4 and AL.99; a stuck DOG spoils homing",
        "`palletizer fault switch x_dog stuck on|off|free`",
    ),
    FaultSpec(
        FaultKind.ENCODER_ERROR,
        '`{"on": true}` (default) / `{"on": false}`',
        "the encoder stops answering: AL.20, held while on (also after power-on)",
        "ALM off, D30 drive bit, the axis coasts to a stop; reset works only once off",
        "`palletizer fault encoder x error [--off]`",
    ),
    FaultSpec(
        FaultKind.POWER,
        '`{"on": false}` cuts / `{"on": true}` restores',
        "cabinet power: the PLC keeps only latched devices, drives and 1PG restart",
        "Modbus silent while off; after: not homed, positions lost, D500 kept",
        "`palletizer fault power off|on`",
    ),
    FaultSpec(
        FaultKind.ESTOP,
        '`{"pressed": true}` (default) / `{"pressed": false}`',
        "the emergency-stop button (X014 and every drive's EM2)",
        "D30 bit 6, M27, drives AL.E6 and servo off; after release: `hmi reset`",
        "`palletizer fault estop press|release`",
    ),
    FaultSpec(
        FaultKind.PULSES_LOST,
        '`{"pulses": 100}` (a whole number ≥ 1)',
        "the next n pulses on the axis's line never reach the drive",
        "the PLC's current value reaches the target, the encoder stands n pulses short "
        "(INP stays on)",
        "`palletizer fault pulse x lost 100`",
    ),
)
BY_KIND = {f.kind: f for f in FAULTS}


@dataclass(frozen=True, slots=True)
class FaultCommand:
    """A parsed command: what, on which axis or switch ("" for the whole cell), the value
    (bool, int, or None to free a stuck switch), and the caller's request id (echoed)."""

    kind: FaultKind
    target: str
    value: bool | int | None
    request_id: str | None = None


class FaultTarget(Protocol):
    """What hosts the devices (the whole cell, or one service) does with each fault; each
    returns a short description of what it did, or raises a PalletizerError."""

    def block_drive(self, axis: str, on: bool) -> str: ...
    def drive_alarm(self, axis: str, code: int) -> str: ...
    def stick_switch(self, switch: str, level: bool | None) -> str: ...
    def encoder_error(self, axis: str, on: bool) -> str: ...
    def power(self, on: bool) -> str: ...
    def estop(self, pressed: bool) -> str: ...
    def lose_pulses(self, axis: str, pulses: int) -> str: ...


_PATTERNS = tuple(
    (kind, re.compile("^" + re.sub(r"<(\w+)>", r"(?P<\1>[^/]+)", kind.value) + "$"))
    for kind in FaultKind
)


def owner(kind: FaultKind, target: str) -> str:
    """The device a fault acts on, so the process hosting it answers: a drive's, encoder's or
    pulse line's fault the drive on that axis (the line ends at its PP/NP input), a switch's
    the mechanics, power and the E-stop the plc (the button is wired to X014 and, through the
    PLC side, to every drive's EM2)."""
    if "<axis>" in kind.value:
        return target
    return MECHANICS if kind is FaultKind.SWITCH_STUCK else PLC


def topic_filters(devices: Collection[str]) -> tuple[str, ...]:
    """The MQTT filters under fault/ that reach exactly the faults of `devices` (all of
    them: the one filter `#`, which also brings unknown commands, answered as errors)."""
    if set(DEVICES) <= set(devices):
        return ("#",)
    out = []
    for kind in FaultKind:
        targets = AXES if "<axis>" in kind.value else ("+",)
        for t in targets:
            if owner(kind, t) in devices:
                out.append(re.sub(r"<\w+>", t, kind.value))
    return tuple(out)


def command_path(topic: str, prefix: str) -> str:
    """The part of `topic` after `<prefix>/fault/`; FaultError if it is not under it."""
    head = f"{prefix}/fault/"
    if not topic.startswith(head):
        raise FaultError(f"fault topic {topic!r}: not under {head}")
    return topic[len(head) :]


def reply_topic(prefix: str, path: str) -> str:
    """Where the answer to palletizer/<cell>/fault/<path> goes."""
    return f"{prefix}/reply/fault/{path}"


def parse_command(path: str, payload: bytes) -> FaultCommand:
    """A command from its topic path (e.g. "drive/x/block") and JSON payload; FaultError
    naming the topic and the rule otherwise."""
    found = next(((k, m) for k, p in _PATTERNS if (m := p.match(path))), None)
    if found is None:
        known = ", ".join(k.value for k in FaultKind)
        raise FaultError(f"fault/{path}: no such fault (known: {known})")
    kind, m = found
    body = _object(path, payload)
    rid = body.pop("id", None)
    request_id = None if rid is None else str(rid)
    target = m.groupdict().get("axis") or m.groupdict().get("switch") or ""
    if "axis" in m.groupdict() and target not in AXES:
        raise FaultError(f"fault/{path}: no axis {target!r} (axes {', '.join(AXES)})")
    if kind is FaultKind.SWITCH_STUCK and target not in SWITCHES:
        raise FaultError(f"fault/{path}: no switch {target!r} ({', '.join(SWITCHES)})")
    value: bool | int | None
    if kind in (FaultKind.DRIVE_BLOCK, FaultKind.ENCODER_ERROR):
        value = _flag(path, body, "on", default=True)
    elif kind is FaultKind.POWER:
        value = _flag(path, body, "on", default=None)
    elif kind is FaultKind.ESTOP:
        value = _flag(path, body, "pressed", default=True)
    elif kind is FaultKind.SWITCH_STUCK:
        if "level" not in body:
            raise FaultError(f'fault/{path}: "level" is required (true, false or null)')
        level = body.pop("level")
        if level is not None and not isinstance(level, bool):
            raise FaultError(f'fault/{path}: "level" {level!r} must be true, false or null')
        value = level
    elif kind is FaultKind.DRIVE_ALARM:
        value = parse_alarm_code(body.pop("code", DEFAULT_ALARM), where=f"fault/{path}")
    else:
        n = body.pop("pulses", None)
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise FaultError(f'fault/{path}: "pulses" {n!r} must be a whole number ≥ 1')
        value = n
    if body:
        raise FaultError(f"fault/{path}: unknown key(s) {', '.join(sorted(body))}")
    return FaultCommand(kind, target, value, request_id)


def parse_alarm_code(code: object, *, where: str) -> int:
    """An MR-J4 alarm code: "AL.10", "10" (hex, as the display shows it) or an int."""
    if isinstance(code, int) and not isinstance(code, bool) and 0 < code <= 0xFF:
        return code
    if isinstance(code, str):
        text = code.strip().upper().removeprefix("AL.")
        if re.fullmatch(r"[0-9A-F]{1,2}", text) and int(text, 16) > 0:
            return int(text, 16)
    raise FaultError(f"{where}: alarm code {code!r} must look like AL.10 (hex 01-FF)")


def apply(target: FaultTarget, cmd: FaultCommand) -> str:
    """Carry out a parsed command on whatever hosts the devices."""
    k, t, v = cmd.kind, cmd.target, cmd.value
    if k is FaultKind.DRIVE_BLOCK:
        return target.block_drive(t, bool(v))
    if k is FaultKind.DRIVE_ALARM:
        return target.drive_alarm(t, int(v or DEFAULT_ALARM))
    if k is FaultKind.SWITCH_STUCK:
        return target.stick_switch(t, None if v is None else bool(v))
    if k is FaultKind.ENCODER_ERROR:
        return target.encoder_error(t, bool(v))
    if k is FaultKind.POWER:
        return target.power(bool(v))
    if k is FaultKind.ESTOP:
        return target.estop(bool(v))
    return target.lose_pulses(t, int(v or 0))


def reply(path: str, payload: bytes, *, done: str = "", error: str = "") -> bytes:
    """The JSON answer to a command (payload: the command's own, for its "id"):
    {"fault": path, "ok": ..., "done" or "error": ..., "id": ...}."""
    body: dict[str, Any] = {"fault": path, "ok": not error}
    body["error" if error else "done"] = error or done
    try:
        rid = json.loads(payload).get("id")
    except (AttributeError, UnicodeDecodeError, ValueError):
        rid = None  # not an object: nothing to echo
    if rid is not None:
        body["id"] = str(rid)
    return json.dumps(body).encode()


def _object(path: str, payload: bytes) -> dict[str, Any]:
    if not payload.strip():
        return {}
    try:
        body = json.loads(payload)
    except (UnicodeDecodeError, ValueError) as exc:
        raise FaultError(f"fault/{path}: payload is not JSON ({exc})") from None
    if not isinstance(body, dict):
        raise FaultError(f"fault/{path}: payload must be a JSON object, got {body!r}")
    return body


def _flag(path: str, body: dict[str, Any], key: str, *, default: bool | None) -> bool:
    value = body.pop(key, default)
    if value is None:
        raise FaultError(f'fault/{path}: "{key}" is required (true or false)')
    if not isinstance(value, bool):
        raise FaultError(f'fault/{path}: "{key}" {value!r} must be true or false')
    return value


def render() -> str:
    """The fault table of docs/services.md."""
    lines = [DOC_BEGIN, "", "| command topic (under `palletizer/<cell>/`) | payload | effect | "
             "visible as | from the command line |", "|---|---|---|---|---|"]  # fmt: skip
    for f in FAULTS:
        cells = (f"`{f.topic}`", f.payload, f.effect, f.visible_as, f.cli)
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    lines += ["", DOC_END]
    return "\n".join(lines)


if __name__ == "__main__":
    print(render())
