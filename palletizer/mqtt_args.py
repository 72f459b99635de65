"""The MQTT flags every cell service shares, and the edge they build (protocols/mqtt.py).

    --mqtt HOST:PORT     publish telemetry to that broker (default: no MQTT)
    --cell NAME          the topic subtree palletizer/NAME/ (default cell1)
    --telemetry-hz HZ    telemetry rounds per wall second (default 10)
    --allow-faults       take fault commands from palletizer/NAME/fault/... (default: refuse)

A per-device service calls `add_mqtt_arguments` and `edge_from_args` with its own telemetry
source, fault target and devices (palletizer/service_mqtt.py); `mqtt_edge` does it for the
whole in-process cell.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Collection
from typing import TYPE_CHECKING

from protocols.faults import DEVICES, FaultTarget
from protocols.mqtt import DEFAULT_RATE_HZ, MqttEdge, TelemetrySource, parse_broker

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


def edge_from_args(
    args: argparse.Namespace,
    *,
    service: str,
    source: TelemetrySource,
    fault_target: FaultTarget,
    devices: Collection[str] = DEVICES,
) -> MqttEdge | None:
    """A service's edge from the flags (its topics, its devices' faults), None without --mqtt."""
    if args.mqtt is None:
        return None
    host, port = args.mqtt
    return MqttEdge(
        host=host,
        port=port,
        cell=args.cell,
        service=service,
        source=source,
        fault_target=fault_target,
        allow_faults=args.allow_faults,
        devices=devices,
        rate_hz=args.telemetry_hz,
    )


def mqtt_edge(args: argparse.Namespace, cell: Cell, *, service: str) -> MqttEdge | None:
    """The whole cell's edge from the flags, or None without --mqtt."""
    from protocols.cell_telemetry import CellFaults, CellTelemetry

    return edge_from_args(
        args, service=service, source=CellTelemetry(cell), fault_target=CellFaults(cell)
    )


def print_mqtt_summary(role: str, edge: MqttEdge | None) -> None:
    """The edge's counters, one line, as a service stops."""
    if edge is None:
        return
    st = edge.stats
    print(f"palletizer {role}: MQTT telemetry: {st.published} published, {st.dropped} "
          f"dropped, {st.connects} connections; faults: {st.faults_applied} applied, "
          f"{st.faults_refused} refused", flush=True)  # fmt: skip
