"""The field link's master side (the PLC service): stations join, every interval one exchange.

The master listens (TCP or a Unix socket); each field service connects, says Hello with its
version and devices, and is welcomed with the shafts' positions and the virtual time, then
reports its lines once. Per interval `interval()` sends every drive its DriveInterval, waits
for the DriveStates, then sends the mechanics its MechInterval and waits for the MechState;
an answer known already (protocols/fieldlink_known.py: a drive at rest or within its
promise, the mechanics inside its bands) is not waited for: such frames are sent
FLUSH_INTERVALS at a time, and every answer is still checked off in order as it comes. A
remote mechanics is sent no interval that would only set its shafts while some shaft is known
only by its drive's promise; `drain()` brings it up to date. A station that closes, breaks
the protocol, or does not answer within `reply_timeout_s` is a dead device from then on: its
connection is closed (a late answer is never applied, no interval is sent twice) and its
drive reads as unpowered (no RD, no INP, ALM open); only a fresh connection (a new Hello: a
power-on) brings it back.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
from collections import deque
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

from emulator.cell.plc_side import DEAD_DRIVE, DriveOutputs, FieldCommand, Switches4
from emulator.mechanics.robot import SwitchStates
from protocols.fieldlink import (
    AXES,
    MECHANICS,
    VERSION,
    DriveState,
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
    drive_interval_bytes,
    encode,
)
from protocols.fieldlink_known import REST, UNKNOWN, KnownAnswers

log = logging.getLogger(__name__)
HELLO_TIMEOUT_S = 5.0
STOPPING = "master stopping"
FLUSH_INTERVALS = 16
"""Frames whose answer is known are sent to a station this many at a time (R, ours)."""
MAX_OWED = 8 * FLUSH_INTERVALS
"""Unanswered frames before the master waits for the station to catch up."""


class _Station(asyncio.Protocol):
    """One field service's connection: its hello first, then its devices' answers."""

    def __init__(self, master: FieldMaster) -> None:
        self.master = master
        self.frames = FrameReader()
        self.transport: asyncio.Transport | None = None
        self.name = "?"
        self.devices: tuple[str, ...] = ()
        self.joined = False  # hello accepted
        self.join_due = 0  # join reports still due (one per device, seq 0)
        self.buffer: list[bytes] = []  # frames with a known answer, not sent yet
        self.pending: list[tuple[int, int]] = []  # their answers: (seq, device index)
        self.expect: deque[tuple[int, int]] = deque()  # answers owed for frames sent, in order
        self.awaiting: tuple[int, int] | None = None  # the answer the exchange waits for
        self.owed_since = 0.0  # loop time of the last progress on `expect`
        self.snapshot: asyncio.Future[str] | None = None
        self.alive = True
        self.hello_timer: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]
        peer = transport.get_extra_info("peername")
        self.name = f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) else "unix socket"
        self.hello_timer = asyncio.get_running_loop().call_later(
            HELLO_TIMEOUT_S, self.refuse, f"no hello within {HELLO_TIMEOUT_S:g} s"
        )

    def data_received(self, data: bytes) -> None:
        try:
            frames = self.frames.feed(data)
            if not self.joined and frames:
                self.master._hello(self, frames.pop(0))
            for f in frames:
                self.master._answer(self, f)
        except FieldLinkError as exc:
            if self.joined:
                self.master._drop(self, str(exc))
            else:
                self.refuse(str(exc))

    def refuse(self, reason: str) -> None:
        """Say why, then close (before the hello was accepted)."""
        log.warning("field link: refused %s: %s", self.name, reason)
        self.alive = False
        if self.transport is not None and not self.transport.is_closing():
            self.transport.write(encode(Refuse(reason)))
            self.transport.close()

    def connection_lost(self, exc: Exception | None) -> None:
        if self.hello_timer is not None:
            self.hello_timer.cancel()
        if self.joined:
            self.master._drop(self, f"connection lost ({exc})" if exc else "closed the link")


@dataclass
class FieldImage:
    """What the master knows of the field: the last lines each device reported."""

    outputs: dict[str, DriveOutputs]
    shafts_enc: dict[str, int]
    switches: Switches4
    gripper_closed: bool = False
    placed: int = 0
    alive: dict[str, bool] = field(default_factory=dict)


class FieldMaster:
    """Listens for field stations and runs the per-interval exchange (see the module doc)."""

    def __init__(
        self,
        *,
        shafts_enc: dict[str, int],
        switches: Switches4,
        host: str = "127.0.0.1",
        port: int = 0,
        path: str | None = None,
        reply_timeout_s: float = 10.0,
    ) -> None:
        self.host, self.port, self.path = host, port, path
        self.reply_timeout_s = reply_timeout_s
        self.image = FieldImage(
            outputs={a: DEAD_DRIVE for a in AXES},
            shafts_enc=dict(shafts_enc),
            switches=switches,
            alive={d: False for d in (*AXES, MECHANICS)},
        )
        self.now_ns = 0
        self.seq = 0
        self.deaths = 0
        self.mechanics_waits = 0  # intervals whose mechanics answer had to be waited for
        self.station_waits = 0  # answers waited for (one per station and exchange)
        self._owner: dict[str, _Station] = {}
        self._server: asyncio.Server | None = None
        self._done: asyncio.Future[None] | None = None
        self._current: tuple[_Station, ...] = ()
        self._last_switches: object = None
        self._joined = asyncio.Event()
        self.known = KnownAnswers()
        self.broken_promises = 0  # answers unlike the promise their interval was sent on
        # a remote mechanics not given the shafts of the last interval (while some were known
        # only by their range: docs/services.md, "Answers known in advance"), and the grip
        self._mech_stale = False
        self._grip = False
        self._mech_sent: tuple[int, int, bool] = (0, 0, False)  # last (seq, dt_ns, grip) sent

    # ---- lifetime ----
    async def __aenter__(self) -> FieldMaster:
        loop = asyncio.get_running_loop()
        if self.path is not None:
            self._server = await loop.create_unix_server(lambda: _Station(self), self.path)
        else:
            self._server = await loop.create_server(
                lambda: _Station(self), self.host, self.port, reuse_address=True
            )
        log.info("field link listening on %s", self.address)
        return self

    async def __aexit__(
        self, et: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._server is not None:
            self._server.close()
        for st in set(self._owner.values()):
            self._drop(st, STOPPING)
        if self._server is not None:
            await self._server.wait_closed()
        if self.path is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path)

    @property
    def address(self) -> str:
        """host:port (the real port when port 0 was asked), or the socket path."""
        if self.path is not None:
            return self.path
        assert self._server is not None
        host, port = self._server.sockets[0].getsockname()[:2]
        return f"{host}:{port}"

    def present(self) -> set[str]:
        """Devices whose station is connected now."""
        return set(self._owner)

    async def wait_for(self, devices: set[str], timeout_s: float | None = None) -> None:
        """Until every device in `devices` has a station (TimeoutError after timeout_s)."""
        async with asyncio.timeout(timeout_s):
            while not all(self.image.alive[d] for d in devices):
                self._joined.clear()
                await self._joined.wait()

    # ---- connections ----
    def _hello(self, st: _Station, hello: Frame) -> None:
        if not isinstance(hello, Hello):
            raise FieldLinkError(f"expected a hello first, got {type(hello).__name__}")
        check_version(hello.version, peer=f"station {st.name}")
        taken = [d for d in hello.devices if d in self._owner]
        if taken:
            raise FieldLinkError(f"devices {', '.join(taken)} already connected")
        if st.hello_timer is not None:
            st.hello_timer.cancel()
        peer, st.name, st.devices = st.name, "+".join(hello.devices), hello.devices
        shafts = tuple(self.image.shafts_enc[a] for a in AXES)
        assert st.transport is not None
        st.transport.write(encode(Welcome(VERSION, self.now_ns, shafts)))  # type: ignore[arg-type]
        for d in hello.devices:
            self._owner[d] = st
        st.joined = True
        st.join_due = len(hello.devices)  # each device reports its lines once on joining
        log.info("field link: %s joined from %s", st.name, peer)

    def _answer(self, st: _Station, f: Frame) -> None:
        image = self.image
        if isinstance(f, SnapshotReply) and st.snapshot is not None:
            st.snapshot.set_result(f.json_text)
            st.snapshot = None
            return
        if not isinstance(f, DriveState | MechState):
            raise FieldLinkError(f"{st.name}: unexpected {type(f).__name__}")
        device = f.axis if isinstance(f, DriveState) else 4
        # only the answer owed next, once (seq 0: a device's one join report)
        if f.seq:
            if not st.expect or st.expect[0] != (f.seq, device):
                raise FieldLinkError(f"{st.name}: answer for interval {f.seq}, not asked")
            st.expect.popleft()
        elif not st.join_due:
            raise FieldLinkError(f"{st.name}: a second join report")
        if isinstance(f, DriveState):
            self._take_drive(st, f)
        else:
            self._take_mechanics(st, f)
        if f.seq:
            st.owed_since = asyncio.get_running_loop().time()
            if st.awaiting == (f.seq, device):
                st.awaiting = None
                self._check_done()
        else:
            st.join_due -= 1
            if not st.join_due:
                for d in st.devices:
                    image.alive[d] = True
                self._joined.set()

    def _take_drive(self, st: _Station, f: DriveState) -> None:
        axis = AXES[f.axis] if f.axis < 4 else "?"
        if axis not in st.devices:
            raise FieldLinkError(f"{st.name}: state of drive {axis}, not its own")
        promise = (f.quiet, f.cap, f.lo, f.hi, f.step)
        if not self.known.answer(f.axis, f.seq, f.outputs, f.position_enc, f.rest, promise):
            # a fault injected in the field service, or a wrong bound: waited for from now on
            self.broken_promises += 1
            log.info("field link: drive %s left its promise at interval %d", axis, f.seq)
        self.image.outputs[axis] = f.outputs
        self.image.shafts_enc[axis] = f.position_enc

    def _take_mechanics(self, st: _Station, f: MechState) -> None:
        if MECHANICS not in st.devices:
            raise FieldLinkError(f"{st.name}: mechanics state, not its device")
        image = self.image
        sw = f.switches
        if sw != self._last_switches:  # (the same SwitchStates objects while unchanged)
            self._last_switches = sw
            image.switches = tuple(SwitchStates(*s) for s in sw)  # type: ignore[assignment]
        image.gripper_closed = f.gripper_closed
        image.placed = f.placed
        self.known.bands = f.bands
        seq, dt_ns, grip = self._mech_sent
        if f.seq == seq or not f.seq:  # nothing sent after it: its promise from here
            self.known.mech_promise(f.seq, dt_ns, grip, f.quiet)

    def _drop(self, st: _Station, why: str) -> None:
        """The station is gone: its devices are dead until a new connection."""
        if not st.alive:
            return
        st.alive = False
        st.awaiting = None
        st.expect.clear()
        st.buffer.clear()
        st.pending.clear()
        for d in st.devices:
            self.known.forget(AXES.index(d) if d in AXES else None)
        self.deaths += 1
        level = logging.INFO if why == STOPPING else logging.WARNING
        log.log(level, "field link: %s lost (%s): dead from t=%d ns", st.name, why, self.now_ns)
        for d in st.devices:
            if self._owner.get(d) is st:
                del self._owner[d]
            self.image.alive[d] = False
            if d in self.image.outputs:
                self.image.outputs[d] = DEAD_DRIVE
        if st.snapshot is not None and not st.snapshot.done():
            st.snapshot.set_exception(FieldLinkError(f"{st.name} lost: {why}"))
        if st.transport is not None:
            st.transport.close()
        self._check_done()

    def _check_done(self) -> None:
        done = self._done
        if done is None or done.done():
            return
        if all(s.awaiting is None for s in self._current):
            done.set_result(None)

    # ---- the exchange ----
    async def interval(self, now_ns: int, dt_ns: int, command: FieldCommand) -> None:
        """One interval: the drives' frames, their answers, the mechanics' frame, its answer
        (in one round trip when one station carries all of them); an answer known already
        (protocols/fieldlink_known.py) is not waited for."""
        terminals, lines, grip = command
        self.seq = seq = self.seq + 1
        self.now_ns = now_ns
        alive, owner, known, image = self.image.alive, self._owner, self.known, self.image
        exact = known.exact
        wait: set[_Station] = set()
        used: set[_Station] = set()
        for k, axis in enumerate(AXES):
            if alive[axis]:
                pp, np = lines[k]
                st = owner[axis]
                st.buffer.append(drive_interval_bytes(k, seq, now_ns, dt_ns, terminals[k], pp, np))
                st.pending.append((seq, k))
                used.add(st)
                if known.drive(k, seq, dt_ns, terminals[k], pp, np) == UNKNOWN:
                    wait.add(st)
        mech = owner.get(MECHANICS) if alive[MECHANICS] else None
        local = mech is not None and all(owner.get(a) is mech and alive[a] for a in AXES)
        s = image.shafts_enc
        if mech is not None and local:  # the station takes the shafts its drives reach
            mech.buffer.append(encode(MechInterval(seq, now_ns, dt_ns, (0, 0, 0, 0), grip, True)))
            mech.pending.append((seq, 4))
            self._mech_sent = (seq, dt_ns, grip)
            if wait or self._mechanics_at(seq, dt_ns, grip) == UNKNOWN:
                wait.add(mech)
        await self._exchange(wait, used)
        self._grip = grip
        if mech is not None and not local and mech.alive:
            how = self._mechanics_at(seq, dt_ns, grip)
            if not all(exact):
                if how == REST:  # it would only set the shafts: not sent
                    self._mech_stale = True
                    self.now_ns = now_ns + dt_ns
                    return
                if how == UNKNOWN:  # its answer needs the shafts: wait for them
                    behind = {owner.get(a) for k, a in enumerate(AXES) if not exact[k]}
                    await self._exchange({st for st in behind if st is not None}, set())
                    how = self._mechanics_at(seq, dt_ns, grip)  # on the shafts themselves
                # PROMISED, the gripper timing its command: sent with the shafts known so far
                # (each inside its band; the next frame or drain() sets them)
            self._mech_stale = not all(exact)
            shafts = (s["x"], s["y"], s["z"], s["w"])
            mech.buffer.append(encode(MechInterval(seq, now_ns, dt_ns, shafts, grip)))
            mech.pending.append((seq, 4))
            self._mech_sent = (seq, dt_ns, grip)
            if how != UNKNOWN:
                await self._exchange(set(), {mech})
            else:
                self.mechanics_waits += 1
                await self._exchange({mech}, set())
        self.now_ns = now_ns + dt_ns

    def _mechanics_at(self, seq: int, dt_ns: int, grip: bool) -> int:
        s = self.image.shafts_enc
        shafts = (s["x"], s["y"], s["z"], s["w"])
        return self.known.mechanics_at(seq, dt_ns, shafts, grip, self.image.gripper_closed)

    async def drain(self) -> None:
        """Wait for every answer owed, then give a remote mechanics the shafts of the last
        interval if it does not have them (a zero-length MechInterval: nothing but the
        shafts): the field as the last interval left it, before a snapshot or a shaft read."""
        await self._exchange({s for s in self._owner.values() if s.alive}, set())
        mech = self._owner.get(MECHANICS)
        if self._mech_stale and mech is not None and mech.alive:
            self._mech_stale = False
            s = self.image.shafts_enc
            shafts = (s["x"], s["y"], s["z"], s["w"])
            mech.buffer.append(encode(MechInterval(self.seq, self.now_ns, 0, shafts, self._grip)))
            mech.pending.append((self.seq, 4))
            self._mech_sent = (self.seq, 0, self._grip)
            await self._exchange({mech}, set())

    async def _exchange(self, wait: set[_Station], also: set[_Station]) -> None:
        """Send the frames buffered for the stations in `wait` and wait for the answer to
        the last one (all before it come first); those for `also` once FLUSH_INTERVALS are
        buffered (waited for too when more than MAX_OWED answers are owed)."""
        waiting = []
        for st in wait | also:
            if st in wait or len(st.buffer) >= FLUSH_INTERVALS:
                self._flush(st, wait=st in wait or len(st.expect) > MAX_OWED)
                if st.awaiting is not None:
                    waiting.append(st)
        if not waiting:
            return
        self.station_waits += len(waiting)
        loop = asyncio.get_running_loop()
        self._done = done = loop.create_future()
        self._current = tuple(waiting)
        timer = loop.call_later(self.reply_timeout_s, self._late)
        try:
            await done
        finally:
            timer.cancel()
            self._done = None

    def _flush(self, st: _Station, *, wait: bool, then: bytes = b"") -> None:
        """Send the station's buffered frames (and `then`): their answers are owed, in order;
        with `wait` the last one is the answer the exchange waits for. A station that has
        answered nothing for `reply_timeout_s` while owing answers is dead."""
        loop = asyncio.get_running_loop()
        if st.expect and loop.time() - st.owed_since > self.reply_timeout_s:
            self._drop(st, f"no answer within {self.reply_timeout_s * 1e3:g} ms")
            return
        if not st.expect:
            st.owed_since = loop.time()
        st.expect.extend(st.pending)
        if wait and st.expect:
            st.awaiting = st.expect[-1]
        data = b"".join(st.buffer) + then
        st.buffer.clear()
        st.pending.clear()
        if data:
            assert st.transport is not None
            st.transport.write(data)

    def _late(self) -> None:
        """The reply deadline passed: every station still owing that answer is dead."""
        for st in self._current:
            if st.awaiting is not None:
                self._drop(st, f"no answer within {self.reply_timeout_s * 1e3:g} ms")

    async def snapshots(self) -> dict[str, Any]:
        """Every live station's devices' snapshots (JSON objects merged), between intervals."""
        await self.drain()
        loop = asyncio.get_running_loop()
        futures = []
        for st in {s for s in self._owner.values() if s.alive}:
            st.snapshot = loop.create_future()
            futures.append(st.snapshot)
            self._flush(st, wait=False, then=encode(SnapshotRequest()))
        merged: dict[str, Any] = {"drives": {}, "last_inputs": {}}
        async with asyncio.timeout(self.reply_timeout_s):
            for text in await asyncio.gather(*futures):
                part = json.loads(text)
                merged["drives"].update(part.pop("drives", {}))
                merged["last_inputs"].update(part.pop("last_inputs", {}))
                merged.update(part)
        return merged
