"""The cell's I/O assignment: which PLC input or output each field signal is wired to.

Declared as data (the defaults below, overridable in the cell description's [io] section) and
documented as a table in docs/cell.md (a test keeps the two equal). The defaults follow the
paper's Fig. 6 where it says (x → Y000/Y010, z → Y001/Y011, y → Y002/Y012, DSZR X000/X001 on
x) and an FX3U-48MT's 24 inputs and 24 outputs for the rest.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from cellspec.devices import DeviceRef, parse_device
from cellspec.errors import ConfigError, DeviceError

# signal -> (default device, meaning)
INPUT_SIGNALS: Mapping[str, tuple[str, str]] = MappingProxyType(
    {
        "x_dog": ("X000", "x near-point DOG switch"),
        "x_zero": ("X001", "x zero signal: the x drive's OP (encoder Z phase)"),
        "z_dog": ("X002", "z near-point DOG switch"),
        "z_zero": ("X003", "z zero signal: the z drive's OP"),
        "y_dog": ("X004", "y near-point DOG switch"),
        "y_zero": ("X005", "y zero signal: the y drive's OP"),
        "x_front_limit": ("X006", "x front limit switch (origin side), ON when tripped"),
        "x_rear_limit": ("X007", "x rear limit switch, ON when tripped"),
        "y_plus_limit": ("X010", "y + limit switch"),
        "y_minus_limit": ("X011", "y - limit switch"),
        "z_plus_limit": ("X012", "z + limit switch"),
        "z_minus_limit": ("X013", "z - limit switch"),
        "estop": ("X014", "emergency stop button, normally closed: ON = released"),
        "x_inp": ("X015", "x drive INP (in position)"),
        "y_inp": ("X016", "y drive INP"),
        "z_inp": ("X017", "z drive INP"),
        "w_inp": ("X020", "w drive INP"),
        "x_alm": ("X021", "x drive ALM (ON = no alarm)"),
        "y_alm": ("X022", "y drive ALM"),
        "z_alm": ("X023", "z drive ALM"),
        "w_alm": ("X024", "w drive ALM"),
        "servo_ready": ("X025", "RD of all four drives, in series"),
        "gripper_closed": ("X026", "gripper closed sensor"),
        "w_dog": (
            "X027",
            "w DOG (also to the 1PG's DOG input): a half-travel cam, ON on the - side",
        ),
    }
)

OUTPUT_SIGNALS: Mapping[str, tuple[str, str]] = MappingProxyType(
    {
        "x_pulse": ("Y000", "x drive PP (pulse train), FX3U high-speed output"),
        "z_pulse": ("Y001", "z drive PP"),
        "y_pulse": ("Y002", "y drive PP"),
        "x_clear": ("Y004", "x drive CR: DSZR's clear signal (fixed: Y004 for Y000)"),
        "z_clear": ("Y005", "z drive CR (fixed: Y005 for Y001)"),
        "y_clear": ("Y006", "y drive CR (fixed: Y006 for Y002)"),
        "x_sign": ("Y010", "x drive NP (sign)"),
        "z_sign": ("Y011", "z drive NP"),
        "y_sign": ("Y012", "y drive NP"),
        "servo_on": ("Y013", "SON of all four drives"),
        "drive_reset": ("Y014", "RES of all four drives"),
        "gripper": ("Y015", "gripper solenoid, ON = close"),
        "alarm_lamp": ("Y016", "alarm lamp"),
    }
)

PULSE_SIGNALS = ("x_pulse", "y_pulse", "z_pulse")


@dataclass(frozen=True, slots=True)
class IoAssignment:
    """Field signal name → PLC device. Every signal of INPUT_SIGNALS/OUTPUT_SIGNALS is present."""

    inputs: Mapping[str, DeviceRef] = field(
        default_factory=lambda: {k: parse_device(v[0]) for k, v in INPUT_SIGNALS.items()}
    )
    outputs: Mapping[str, DeviceRef] = field(
        default_factory=lambda: {k: parse_device(v[0]) for k, v in OUTPUT_SIGNALS.items()}
    )

    def channel(self, axis: str) -> int:
        """The FX3U pulse channel (0-2 for Y000-Y002) that drives an axis (x, y or z)."""
        return self.outputs[f"{axis}_pulse"].index


def build_io(
    inputs: Mapping[str, str], outputs: Mapping[str, str], *, file: str = "<io>"
) -> IoAssignment:
    """Defaults overridden by `inputs` / `outputs` (signal → device name), validated:
    known signal names, X devices for inputs, Y devices for outputs, no device used twice,
    pulse outputs on Y000-Y002."""
    ins = {k: v[0] for k, v in INPUT_SIGNALS.items()}
    outs = {k: v[0] for k, v in OUTPUT_SIGNALS.items()}
    for section, given, table, kind in (
        ("io.inputs", inputs, ins, "X"),
        ("io.outputs", outputs, outs, "Y"),
    ):
        for name, device in given.items():
            key = f"{section}.{name}"
            if name not in table:
                known = ", ".join(sorted(table))
                raise ConfigError(f"unknown signal {name!r} (known: {known})", file=file, key=key)
            try:
                ref = parse_device(str(device))
            except DeviceError as exc:
                raise ConfigError(f"value {device!r}: {exc}", file=file, key=key) from exc
            if ref.kind != kind:
                raise ConfigError(
                    f"value {device!r} breaks the rule: must be a {kind} device", file=file, key=key
                )
            table[name] = str(device).upper()
    refs_in = {k: parse_device(v) for k, v in ins.items()}
    refs_out = {k: parse_device(v) for k, v in outs.items()}
    for section, refs in (("io.inputs", refs_in), ("io.outputs", refs_out)):
        seen: dict[DeviceRef, str] = {}
        for name, ref in refs.items():
            if ref in seen:
                raise ConfigError(
                    f"value {ref} breaks the rule: one device per signal "
                    f"(also used by {seen[ref]})",
                    file=file,
                    key=f"{section}.{name}",
                )
            seen[ref] = name
    channels = sorted(refs_out[s].index for s in PULSE_SIGNALS)
    if channels != [0, 1, 2]:
        raise ConfigError(
            "pulse outputs must be Y000, Y001 and Y002 in some order (the FX3U's high-speed "
            "outputs)",
            file=file,
            key="io.outputs",
        )
    for axis in ("x", "y", "z"):
        pulse, clear = refs_out[f"{axis}_pulse"], refs_out[f"{axis}_clear"]
        if clear.index != pulse.index + 4:
            raise ConfigError(
                f"value {clear} breaks the rule: the FX3U's clear signal for {pulse} is "
                f"Y{pulse.index + 4:03o}",
                file=file,
                key=f"io.outputs.{axis}_clear",
            )
    return IoAssignment(inputs=refs_in, outputs=refs_out)
