"""The field link's station side: one or more field devices (drives, mechanics) behind one
connection to the PLC service.

It connects (retrying only until the first Welcome: before that no pulse has moved), says
Hello, builds its devices from the cell description at the shafts the Welcome gives, reports
their lines once (seq 0), then answers every interval frame with the devices' new state. It
never reconnects: if the master goes away the station ends (a fresh start is a power-on).
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
from collections.abc import Callable
from typing import Any

from cellspec.description import CellDescription
from emulator.cell.config import emulator_config
from emulator.cell.field import DriveStation, MechanicsStation
from emulator.drive.mrj4a import MRJ4A
from emulator.mechanics.robot import Robot
from protocols.fieldlink import (
    AXES,
    I64_MAX,
    I64_MIN,
    MECHANICS,
    VERSION,
    DriveInterval,
    FieldLinkError,
    Frame,
    FrameReader,
    Hello,
    MechInterval,
    MechState,
    Refuse,
    SnapshotReply,
    SnapshotRequest,
    Welcome,
    check_version,
    drive_state_bytes,
    encode,
)

log = logging.getLogger(__name__)


async def open_link(
    address: str, protocol: Callable[[], asyncio.Protocol], *, retry_s: float = 10.0
) -> asyncio.BaseTransport:
    """Connect to host:port (or a Unix socket path, anything with a '/'), retrying for
    retry_s while nothing listens yet."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + retry_s
    while True:
        try:
            if "/" in address:
                transport, _ = await loop.create_unix_connection(protocol, address)
            else:
                host, _, port = address.rpartition(":")
                transport, _ = await loop.create_connection(
                    protocol, host or "127.0.0.1", int(port)
                )
            return transport
        except (ConnectionRefusedError, FileNotFoundError):
            if loop.time() >= deadline:
                raise
            await asyncio.sleep(0.1)


def _i64(v: int | float) -> int:
    """A band end as the frame carries it (±inf: the i64 ends)."""
    return I64_MIN if v == -math.inf else I64_MAX if v == math.inf else int(v)


class _Link(asyncio.Protocol):
    """The station's connection: the welcome first, then every frame answered at once."""

    def __init__(self, station: FieldStation, address: str) -> None:
        self.station = station
        self.address = address
        self.frames = FrameReader()
        self.transport: asyncio.Transport | None = None
        self.ended: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self.closing = False  # we close it (stopping): not the plc going away

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        transport.write(encode(Hello(self.station.version, self.station.devices)))

    def data_received(self, data: bytes) -> None:
        assert self.transport is not None
        try:
            frames = self.frames.feed(data)
            out = []
            if not self.station.joined and frames:
                out.append(self.station.welcome(frames.pop(0), self.address))
                log.info("field link: %s joined %s", "+".join(self.station.devices), self.address)
            handle = self.station.handle
            out += [handle(f) for f in frames]
        except FieldLinkError as exc:
            self._end(exc)
            return
        self.transport.write(b"".join(out))

    def _end(self, exc: Exception | None) -> None:
        if not self.ended.done():
            if exc is None:
                self.ended.set_result(None)
            else:
                self.ended.set_exception(exc)
        if self.transport is not None:
            self.transport.close()

    def connection_lost(self, exc: Exception | None) -> None:
        if not self.station.joined and not self.ended.done():
            exc = FieldLinkError(f"{self.address} closed the link before welcoming us")
        elif exc is None and not self.closing:
            log.warning("field link: the plc at %s closed the link", self.address)
        self._end(exc)


class FieldStation:
    """The devices a field service carries, and its side of the link."""

    def __init__(
        self, desc: CellDescription, devices: tuple[str, ...], *, version: int = VERSION
    ) -> None:
        self.desc = desc
        self.devices = devices
        self.version = version
        self.drives: dict[int, DriveStation] = {}
        self.mechanics: MechanicsStation | None = None
        self.joined = False
        self.intervals = 0

    def _build(self, welcome: Welcome) -> None:
        emu = emulator_config(self.desc)
        shafts = dict(zip(AXES, welcome.shafts_enc, strict=True))
        for k, a in enumerate(AXES):
            if a in self.devices:
                drive = MRJ4A(emu.drives[a], name=a)
                drive.place_shaft(shafts[a])
                self.drives[k] = DriveStation(drive)
        if MECHANICS in self.devices:
            robot = Robot(self.desc.geometry, self.desc.axes, emu.switches)
            robot.set_motor_positions(*welcome.shafts_enc)
            self.mechanics = MechanicsStation(
                robot,
                gripper_close_ns=emu.gripper_close_time_ms * 1_000_000,
                gear=lambda a: emu.drives[a].gear(),
            )

    def _drive_state(self, k: int, seq: int) -> bytes:
        d = self.drives[k].drive
        return drive_state_bytes(k, seq, d.outputs(), d.position_enc, d.at_rest(), d.promise())

    def _mech_state(self, seq: int) -> bytes:
        m = self.mechanics
        assert m is not None
        robot = m.robot
        switches = tuple((s.dog, s.limit_min, s.limit_max) for s in robot.switch_states)
        bands = tuple((_i64(lo), _i64(hi)) for lo, hi in robot.switch_bands())
        quiet = m.gripper_quiet()
        return encode(
            MechState(seq, switches, robot.gripper_closed, len(m.placements), bands, quiet)
        )

    def snapshot(self) -> dict[str, Any]:
        """This station's devices in the Cell snapshot's form (parts of it)."""
        out: dict[str, Any] = {
            "drives": {AXES[k]: st.drive.snapshot() for k, st in self.drives.items()},
            "last_inputs": {AXES[k]: list(st.last_inputs) for k, st in self.drives.items()},
        }
        if self.mechanics is not None:
            out.update(self.mechanics.snapshot())
        return out

    def handle(self, frame: Frame) -> bytes:
        """The answer to one frame from the master."""
        if isinstance(frame, DriveInterval):
            st = self.drives.get(frame.axis)
            if st is None:
                raise FieldLinkError(f"interval for drive {frame.axis}, not carried here")
            st.interval(frame.dt_ns, frame.terminals, frame.pp, frame.np)
            self.intervals += 1
            return self._drive_state(frame.axis, frame.seq)
        if isinstance(frame, MechInterval):
            if self.mechanics is None:
                raise FieldLinkError("mechanics interval, but no mechanics here")
            shafts = frame.shafts_enc
            if frame.local_shafts:
                if len(self.drives) != 4:
                    raise FieldLinkError("mechanics interval with local shafts, but not 4 drives")
                d = self.drives
                shafts = tuple(d[k].drive.position_enc for k in range(4))  # type: ignore[assignment]
            self.mechanics.interval(frame.now_ns, frame.dt_ns, shafts, frame.grip)
            return self._mech_state(frame.seq)
        if isinstance(frame, SnapshotRequest):
            return encode(SnapshotReply(json.dumps(self.snapshot())))
        raise FieldLinkError(f"unexpected {type(frame).__name__} from the master")

    def welcome(self, first: Frame, address: str) -> bytes:
        """Take the master's first answer (Welcome or Refuse); the join reports to send."""
        if isinstance(first, Refuse):
            raise FieldLinkError(f"refused by the plc at {address}: {first.reason}")
        if not isinstance(first, Welcome):
            raise FieldLinkError(f"expected a welcome, got {type(first).__name__}")
        check_version(first.version, ours=self.version, peer=f"the plc at {address}")
        self._build(first)
        self.joined = True
        join = [self._drive_state(k, 0) for k in self.drives]
        if self.mechanics is not None:
            join.append(self._mech_state(0))
        return b"".join(join)

    async def run(self, address: str, *, retry_s: float = 10.0) -> None:
        """Join the master at `address` and serve until it closes the link (then return) or
        the task is cancelled; FieldLinkError if refused or sent a broken frame."""
        link: list[_Link] = []

        def make() -> _Link:
            link.append(_Link(self, address))
            return link[-1]

        transport = await open_link(address, make, retry_s=retry_s)
        try:
            await link[-1].ended
        finally:
            self.joined = False
            link[-1].closing = True
            transport.close()
