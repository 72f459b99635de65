"""Conditions on the cell's signals, in the words of the register contract: what a scenario's
`when` and `expect` and the pytest plugin's `expect(...)` test.

    condition(flag="st_move_done")                 # the status bit is ON
    condition(flag="st_homed", value=False)        # ... OFF
    condition(alarm="x drive alarm")               # that bit of alarm_code (D30) is set
    condition(alarm_bit=6)                         # bit 6 (emergency stop) is set
    condition(signal="freq:x", above=40_000)       # any trace signal, compared
    condition(signal="D8340:32", value=20_000)

A bad name raises `ConditionError` naming it and listing what is allowed.
"""

from __future__ import annotations

from dataclasses import dataclass

from cellspec.errors import PalletizerError
from palletizer.hil.signals import Kind, SignalError, parse_signals
from palletizer.hil.trace import Value
from protocols import contract

_ALARMS = {text.lower(): bit for bit, text in contract.ALARM_BITS.items()}
_FLAGS = tuple(e.name for e in contract.ENTRIES if e.ref.kind == "M")


class ConditionError(PalletizerError):
    """A condition that names no signal, or names one that does not exist."""


@dataclass(frozen=True, slots=True)
class Condition:
    """`signal` compared with `value` by `op` (==, >, <, bit_on, bit_off); `text` says it."""

    signal: str
    op: str
    value: Value
    text: str

    def holds(self, current: Value | None) -> bool:
        if current is None:
            return False
        if self.op == "==":
            return current == self.value
        if self.op == ">":
            return float(current) > float(self.value)
        if self.op == "<":
            return float(current) < float(self.value)
        on = bool(int(current) >> int(self.value) & 1)
        return on if self.op == "bit_on" else not on


def alarm_bit_of(name: str) -> int:
    """The alarm_code bit of an alarm's contract text ("x drive alarm" → 0)."""
    bit = _ALARMS.get(name.strip().lower())
    if bit is None:
        raise ConditionError(
            f"alarm {name!r}: not an alarm of the register contract (one of: "
            + "; ".join(contract.ALARM_BITS.values())
            + ")"
        )
    return bit


def condition(
    *,
    flag: str | None = None,
    alarm: str | None = None,
    alarm_bit: int | None = None,
    signal: str | None = None,
    value: Value | None = None,
    above: float | None = None,
    below: float | None = None,
) -> Condition:
    """One condition; exactly one of flag, alarm, alarm_bit, signal names what it tests."""
    given = [
        k
        for k, v in (("flag", flag), ("alarm", alarm), ("alarm_bit", alarm_bit), ("signal", signal))
        if v is not None
    ]
    if len(given) != 1:
        raise ConditionError(
            "a condition names exactly one of flag, alarm, alarm_bit, signal "
            f"(got {', '.join(given) or 'none'})"
        )
    if alarm is not None or alarm_bit is not None:
        if above is not None or below is not None:
            raise ConditionError("an alarm condition takes value = true/false, not above/below")
        bit = alarm_bit_of(alarm) if alarm is not None else int(alarm_bit or 0)
        if bit not in contract.ALARM_BITS:
            raise ConditionError(f"alarm_bit {bit}: the contract's bits are 0-9 (ALARM_BITS)")
        on = True if value is None else bool(value)
        what = contract.ALARM_BITS[bit]
        return Condition(
            "alarm_code",
            "bit_on" if on else "bit_off",
            bit,
            f"alarm bit {bit} ({what}) {'on' if on else 'off'}",
        )
    if flag is not None:
        if flag not in _FLAGS:
            raise ConditionError(f"flag {flag!r}: not a contract bit (one of {', '.join(_FLAGS)})")
        signal = flag
    assert signal is not None
    try:
        (parsed,) = parse_signals([signal])[:1]
    except SignalError as exc:
        raise ConditionError(str(exc)) from None
    if (above is not None or below is not None) and value is not None:
        raise ConditionError(f"{signal}: give value, or above/below, not both")
    if above is not None and below is not None:
        raise ConditionError(f"{signal}: give above or below, not both (two expectations)")
    if above is not None:
        return Condition(parsed.name, ">", above, f"{parsed.name} above {above:g}")
    if below is not None:
        return Condition(parsed.name, "<", below, f"{parsed.name} below {below:g}")
    if parsed.kind is Kind.BIT:
        on = True if value is None else bool(value)
        return Condition(parsed.name, "==", on, f"{parsed.name} {'on' if on else 'off'}")
    if value is None or isinstance(value, bool):
        raise ConditionError(f"{signal}: a number signal needs value, above or below")
    return Condition(parsed.name, "==", value, f"{parsed.name} = {value:g}")
