"""The cabinet services' MQTT edges: each service publishes the topics of the devices it hosts
and takes only their faults (protocols/device_telemetry.py, protocols/faults.py `owner`), so
in the cabinet a drive's fault reaches that drive's service and the E-stop the plc's.

    palletizer plc       plc/status, job/progress, axis/<a>/position; fault/estop (power:
                         refused, see DeviceFaults.power); plus the devices of --field
    palletizer drive     drive/<a>/alarm, drive/<a>/encoder; fault/drive/<a>/...,
                         fault/encoder/<a>/error, fault/pulse/<a>/lost
    palletizer mechanics switches, robot/joints, gripper; fault/switch/<s>/stuck; plus the
                         drives of --drives
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Callable

from cellspec.description import CellDescription
from emulator.cell.faults import LineFaults
from emulator.drive.mrj4a import MRJ4A
from palletizer.mqtt_args import edge_from_args
from protocols.device_telemetry import (
    DeviceFaults,
    DeviceTelemetry,
    DriveTopics,
    MechanicsTopics,
    PlcTopics,
    Topics,
)
from protocols.faults import PLC
from protocols.fieldlink import AXES, MECHANICS, DriveInterval, Frame, MechInterval
from protocols.fieldlink_runtime import LinkedPlc
from protocols.fieldlink_station import FieldStation
from protocols.mqtt import MqttEdge


class HostedStation(FieldStation):
    """A field station that also keeps the virtual time and an interval count for its
    telemetry, and takes the pulses lost on its drives' lines (fault/pulse/<a>/lost) before
    its drives count them."""

    def __init__(self, desc: CellDescription, devices: tuple[str, ...]) -> None:
        super().__init__(desc, devices)
        self.line_faults = LineFaults()
        self.now_ns = 0
        self.scans = 0  # interval frames taken: no new frame, no new telemetry

    def handle(self, frame: Frame) -> bytes:
        if isinstance(frame, DriveInterval):
            self.now_ns = frame.now_ns + frame.dt_ns
            self.scans += 1
            if self.line_faults.pending_pls:
                pp, np = self.line_faults.take(AXES[frame.axis], frame.pp, frame.np)
                frame = dataclasses.replace(frame, pp=pp, np=np)
        elif isinstance(frame, MechInterval):
            self.now_ns = frame.now_ns + frame.dt_ns
            self.scans += 1
        return super().handle(frame)

    def drive(self, axis: str) -> Callable[[], MRJ4A | None]:
        k = AXES.index(axis)

        def get() -> MRJ4A | None:
            st = self.drives.get(k)
            return None if st is None else st.drive

        return get


def _field_parts(
    station: HostedStation,
) -> tuple[list[Topics], dict[str, Callable[[], MRJ4A | None]]]:
    axes = [a for a in AXES if a in station.devices]
    parts: list[Topics] = [DriveTopics(a, station.drive(a)) for a in axes]
    if MECHANICS in station.devices:
        parts.append(MechanicsTopics(lambda: station.mechanics))
    return parts, {a: station.drive(a) for a in axes}


def station_edge(args: argparse.Namespace, station: HostedStation, service: str) -> MqttEdge | None:
    """A drive or mechanics service's edge from the MQTT flags (None without --mqtt)."""
    parts, drives = _field_parts(station)
    faults = DeviceFaults(
        drives=drives, lines=lambda: station.line_faults, mechanics=lambda: station.mechanics
    )
    return edge_from_args(args, service=service, source=DeviceTelemetry(station, parts),
                          fault_target=faults, devices=station.devices)  # fmt: skip


def plc_edge(
    args: argparse.Namespace, linked: LinkedPlc, station: HostedStation | None
) -> MqttEdge | None:
    """The plc service's edge: the PLC half, and the field devices it carries (--field)."""
    parts: list[Topics] = [PlcTopics(linked)]
    drives: dict[str, Callable[[], MRJ4A | None]] = {}
    devices: tuple[str, ...] = (PLC,)
    if station is not None:
        field, drives = _field_parts(station)
        parts += field
        devices += station.devices

    def estop(pressed: bool) -> None:
        linked.plc.estop_pressed = pressed

    faults = DeviceFaults(
        drives=drives,
        lines=lambda: None if station is None else station.line_faults,
        mechanics=lambda: None if station is None else station.mechanics,
        estop=estop,
    )
    return edge_from_args(args, service="plc", source=DeviceTelemetry(linked, parts),
                          fault_target=faults, devices=devices)  # fmt: skip
