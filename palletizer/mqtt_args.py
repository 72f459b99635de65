"""The MQTT flags every cell service shares, and the edge they build (protocols/mqtt.py).

    --mqtt HOST:PORT     publish telemetry to that broker (default: no MQTT)
    --cell NAME          the topic subtree palletizer/NAME/ (default cell1)
    --telemetry-hz HZ    telemetry rounds per wall second (default 10)
    --allow-faults       take fault commands from palletizer/NAME/fault/... (default: refuse)

A per-device service calls `add_mqtt_arguments` and builds its `MqttEdge` with its own
telemetry source and fault target; `mqtt_edge` does it for the whole in-process cell.
"""

from __future__ import annotations

import argparse
import math
import re
from typing import TYPE_CHECKING

from protocols.mqtt import DEFAULT_RATE_HZ, MqttEdge, parse_broker

if TYPE_CHECKING:  # the fault client uses the parsers here and never loads the emulator
    from emulator.cell import Cell

DEFAULT_CELL = "cell1"


def broker(text: str) -> tuple[str, int]:
    """--mqtt / --broker HOST:PORT."""
    try:
        return parse_broker(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def cell_name(text: str) -> str:
    """--cell: one MQTT topic level (letters, digits, - and _)."""
    if not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", text):
        raise argparse.ArgumentTypeError(
            f"--cell {text!r}: use 1-64 letters, digits, '-' or '_' (one topic level)"
        )
    return text


def rate_hz(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--telemetry-hz {text!r}: not a number") from None
    if not 0 < value <= 1000 or math.isnan(value):
        raise argparse.ArgumentTypeError(f"--telemetry-hz {text!r}: must be > 0 and ≤ 1000")
    return value


def add_mqtt_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("MQTT telemetry and fault injection")
    g.add_argument("--mqtt", type=broker, default=None, metavar="HOST:PORT",
                   help="publish telemetry to this MQTT broker (default: none)")  # fmt: skip
    g.add_argument("--cell", type=cell_name, default=DEFAULT_CELL,
                   help=f"topic subtree palletizer/CELL/ (default {DEFAULT_CELL})")  # fmt: skip
    g.add_argument("--telemetry-hz", type=rate_hz, default=DEFAULT_RATE_HZ, metavar="HZ",
                   help=f"telemetry rounds per second (default {DEFAULT_RATE_HZ:g})")  # fmt: skip
    g.add_argument("--allow-faults", action="store_true",
                   help="take fault commands on palletizer/CELL/fault/...")  # fmt: skip


def mqtt_edge(args: argparse.Namespace, cell: Cell, *, service: str) -> MqttEdge | None:
    """The whole cell's edge from the flags, or None without --mqtt."""
    if args.mqtt is None:
        return None
    from protocols.cell_telemetry import CellFaults, CellTelemetry

    host, port = args.mqtt
    return MqttEdge(
        host=host,
        port=port,
        cell=args.cell,
        service=service,
        source=CellTelemetry(cell),
        fault_target=CellFaults(cell),
        allow_faults=args.allow_faults,
        rate_hz=args.telemetry_hz,
    )
