"""The fault table (protocols/faults.py) as data: every kind has one row, the docs hold the
generated table, and commands parse to what their topic and payload say (or a one-line error
naming the topic and the rule)."""

from __future__ import annotations

from pathlib import Path

import pytest

from protocols import faults
from protocols.faults import FaultCommand, FaultError, FaultKind, parse_command

ROOT = Path(__file__).resolve().parents[2]


def test_one_row_per_kind_and_the_docs_hold_the_table() -> None:
    assert [f.kind for f in faults.FAULTS] == list(FaultKind)
    page = (ROOT / "docs/services.md").read_text(encoding="utf-8")
    start, end = page.index(faults.DOC_BEGIN), page.index(faults.DOC_END)
    assert page[start : end + len(faults.DOC_END)] == faults.render(), (
        "run: python -m protocols.faults"
    )


@pytest.mark.parametrize(
    ("path", "payload", "want"),
    [
        ("drive/x/block", b"", FaultCommand(FaultKind.DRIVE_BLOCK, "x", True)),
        ("drive/w/block", b'{"on": false}', FaultCommand(FaultKind.DRIVE_BLOCK, "w", False)),
        ("drive/y/alarm", b'{"code": "AL.16"}', FaultCommand(FaultKind.DRIVE_ALARM, "y", 0x16)),
        ("drive/y/alarm", b"{}", FaultCommand(FaultKind.DRIVE_ALARM, "y", 0x10)),
        ("switch/z_limit_max/stuck", b'{"level": null}',
         FaultCommand(FaultKind.SWITCH_STUCK, "z_limit_max", None)),
        ("encoder/z/error", b'{"id": 7}', FaultCommand(FaultKind.ENCODER_ERROR, "z", True, "7")),
        ("power", b'{"on": false}', FaultCommand(FaultKind.POWER, "", False)),
        ("estop", b'{"pressed": false}', FaultCommand(FaultKind.ESTOP, "", False)),
        ("pulse/x/lost", b'{"pulses": 12}', FaultCommand(FaultKind.PULSES_LOST, "x", 12)),
    ],
)  # fmt: skip
def test_commands_parse(path: str, payload: bytes, want: FaultCommand) -> None:
    assert parse_command(path, payload) == want


@pytest.mark.parametrize(
    ("path", "payload", "message"),
    [
        ("power", b"{}", 'fault/power: "on" is required (true or false)'),
        ("power", b'{"on": 1}', 'fault/power: "on" 1 must be true or false'),
        ("estop", b"[1]", "fault/estop: payload must be a JSON object, got [1]"),
        ("estop", b"{oops", "fault/estop: payload is not JSON"),
        ("switch/x_dog/stuck", b"{}", 'fault/switch/x_dog/stuck: "level" is required'),
        ("switch/x_door/stuck", b'{"level": true}', "no switch 'x_door'"),
        ("pulse/x/lost", b'{"pulses": true}', '"pulses" True must be a whole number ≥ 1'),
        ("drive/x/alarm", b'{"code": "AL.00"}', "alarm code 'AL.00' must look like AL.10"),
        ("drive/x", b"", "fault/drive/x: no such fault"),
    ],
)
def test_bad_commands_name_the_topic_and_the_rule(path: str, payload: bytes, message: str) -> None:
    with pytest.raises(FaultError) as err:
        parse_command(path, payload)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_topics_and_replies() -> None:
    assert faults.command_path("palletizer/c/fault/drive/x/block", "palletizer/c") == (
        "drive/x/block"
    )
    with pytest.raises(FaultError, match="not under palletizer/c/fault/"):
        faults.command_path("palletizer/d/fault/power", "palletizer/c")
    assert faults.reply_topic("palletizer/c", "power") == "palletizer/c/reply/fault/power"
    assert faults.reply("power", b'{"id": "a"}', done="power off") == (
        b'{"fault": "power", "ok": true, "done": "power off", "id": "a"}'
    )
    assert faults.reply("power", b"garbage", error="bad") == (
        b'{"fault": "power", "ok": false, "error": "bad"}'
    )


def _matches(topic_filter: str, topic: str) -> bool:
    """MQTT 3.1.1 filter matching (section 4.7): '+' one level, '#' the rest."""
    f, t = topic_filter.split("/"), topic.split("/")
    for i, part in enumerate(f):
        if part == "#":
            return True
        if i >= len(t) or (part != "+" and part != t[i]):
            return False
    return len(f) == len(t)


@pytest.mark.parametrize(
    ("path", "owner"),
    [
        ("drive/x/block", "x"),
        ("drive/z/alarm", "z"),
        ("encoder/y/error", "y"),
        ("pulse/w/lost", "w"),
        ("switch/z_dog/stuck", "mechanics"),
        ("switch/x_limit_max/stuck", "mechanics"),
        ("estop", "plc"),
        ("power", "plc"),
    ],
)
def test_each_fault_reaches_exactly_the_service_of_its_device(path: str, owner: str) -> None:
    body = {"stuck": b'{"level": true}', "lost": b'{"pulses": 5}', "power": b'{"on": true}'}
    cmd = faults.parse_command(path, body.get(path.rpartition("/")[2], b"{}"))
    assert faults.owner(cmd.kind, cmd.target) == owner
    hearing = {d for d in faults.DEVICES if any(_matches(f, path)
                                                for f in faults.topic_filters({d}))}  # fmt: skip
    assert hearing == {owner}
    # a process hosting every device hears everything, unknown commands too
    assert faults.topic_filters(set(faults.DEVICES)) == ("#",)
    # the mechanics carrying all four drives hears theirs too, not the plc's
    both = faults.topic_filters({"mechanics", *faults.AXES})
    assert any(_matches(f, path) for f in both) == (owner != "plc")
