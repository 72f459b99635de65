"""`status` as an operator reads it: NOT HOMED in plain words, positions marked unreferenced
(after power-on, an e-stop or a drive alarm the program drops st_homed, M20)."""

from __future__ import annotations

from hmi.client import PlcStatus

ST_HOMED_BIT = 20 - 10  # D20 bit n = M(10 + n); st_homed is M20 (docs/register-map.md)
ST_ESTOP_BIT = 27 - 10
ST_ALARM_BIT = 26 - 10


def status(bits: int, alarm: int = 0) -> PlcStatus:
    return PlcStatus(bits, alarm, (0, 0, 0, 0), (10, 20, 30, 40), 0)


def test_not_homed_says_so_and_marks_the_positions() -> None:
    text = status(0).describe()
    assert text.splitlines()[0].startswith("state: NOT HOMED")
    assert "UNREFERENCED" in text and "x=10 y=20 z=30 w=40" in text


def test_after_an_estop_the_positions_are_unreferenced() -> None:
    text = status(1 << ST_ESTOP_BIT | 1 << ST_ALARM_BIT, alarm=1 << 6).describe()
    assert "NOT HOMED" in text and "EMERGENCY STOP" in text and "UNREFERENCED" in text
    assert "emergency stop" in text  # the alarm bit spelled out


def test_homed_shows_plain_positions() -> None:
    text = status(1 << ST_HOMED_BIT).describe()
    assert text.splitlines()[0] == "state: homed"
    assert "UNREFERENCED" not in text and "positions (pls): x=10" in text
