"""The field link: the cabinet's wires between the PLC service and the field services, as frames.

Pure (no I/O), after h11: `encode(frame)` gives bytes, `FrameReader.feed(bytes)` gives the
complete frames received so far or raises FieldLinkError; the asyncio edges
(protocols/fieldlink_master.py, protocols/fieldlink_station.py) own the sockets.

A frame is a 4-byte big-endian length (of what follows), a 1-byte type and a fixed body (struct
formats below, big-endian). Per scan interval the master sends each drive one DriveInterval
(its input terminals for the interval, and what its PP/NP lines carried: a LineSignal each,
pulse count and rest level) and gets one DriveState (its outputs and shaft position at the
interval's end, and whether it rests servo-locked); then it sends the mechanics one
MechInterval (the four shafts, the gripper solenoid) and gets one MechState (the switches, the
gripper sensor, the shaft bands inside which no switch changes). Timing inside an interval is
the LineSignal's rule (emulator/signals.py): the interval starts at `now_ns` and lasts `dt_ns`;
a rest-level change happens at its start, before its pulses; the pulses are spread evenly over
it (the drive's command moves at count / dt_ns); every input is sampled at its start. No pulse
timestamps: the in-process cell gives its drives nothing more either (docs/services.md, "Timing
inside the interval"). The lines themselves are declared once, in protocols/fieldlink_lines.py,
against the cell's wiring table (emulator/cell/wiring.py).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Final

from cellspec.errors import PalletizerError
from emulator.signals import LineSignal

VERSION: Final = 3
"""The field link's version, exchanged in Hello/Welcome; a mismatch is refused. Version 2:
DriveInterval levels b2-b3 carry the lines' zero_stop (the interrupt-timed zero signal),
DriveState b4 says a drive is at rest, MechState carries the shaft bands inside which the
switches cannot change. Version 3: DriveState carries the drive's promise (quiet, cap, lo,
hi: `MRJ4A.promise`), MechState the gripper's (quiet: `MechanicsStation.gripper_quiet`)."""
MAX_FRAME_BYTES: Final = 1 << 24  # a snapshot is the largest frame (~100 kB)
I64_MIN: Final = -(1 << 63)
I64_MAX: Final = (1 << 63) - 1
"""A band without a switch point below (above) it: the open ends, as i64."""
AXES: Final = ("x", "y", "z", "w")
MECHANICS: Final = "mechanics"
DEVICES: Final = (*AXES, MECHANICS)
"""What a station can carry: the four drives (by axis) and the mechanics."""


class FieldLinkError(PalletizerError):
    """A frame that breaks the protocol, or a peer that refused us (the message says which)."""


# ---- the frames --------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Hello:
    """Station → master on connect: the link version and the devices it carries."""

    version: int
    devices: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Welcome:
    """Master → station: accepted; the shafts' positions now (enc) and the virtual time."""

    version: int
    now_ns: int
    shafts_enc: tuple[int, int, int, int]


@dataclass(frozen=True, slots=True)
class Refuse:
    """Either way, then the connection closes: why (one line)."""

    reason: str


@dataclass(frozen=True, slots=True)
class DriveInterval:
    """Master → drive: the interval [now_ns, now_ns + dt_ns), the terminals
    (SON, LSP, LSN, EM2, RES, CR) and what PP and NP carried over it."""

    axis: int
    seq: int
    now_ns: int
    dt_ns: int
    terminals: tuple[bool, bool, bool, bool, bool, bool]
    pp: LineSignal
    np: LineSignal


@dataclass(frozen=True, slots=True)
class DriveState:
    """Drive → master at the interval's end: (OP, INP, ALM, RD), the shaft (enc), and `rest`
    (outputs b4): servo-locked at rest, so an interval with no pulse and the same levels and
    terminals changes nothing (the master need not wait for that answer). The promise
    (`MRJ4A.promise`): for `quiet` further intervals like this one (length, levels,
    terminals) with at most `cap` pulses on either line, the outputs stay these and the
    shaft stays inside [lo, hi], m intervals on within m * step of position_enc (step < 0:
    moving down) (quiet 0: no promise)."""

    axis: int
    seq: int
    outputs: tuple[bool, bool, bool, bool]
    position_enc: int
    rest: bool = False
    quiet: int = 0
    cap: int = 0
    lo: int = 0
    hi: int = 0
    step: int = 0


@dataclass(frozen=True, slots=True)
class MechInterval:
    """Master → mechanics: the shafts where the interval left them, the gripper solenoid.
    With `local_shafts` (flags b1) the station carries every drive too and takes their shafts
    from this very interval (the master sent their DriveIntervals first, in the same write):
    one round trip instead of two."""

    seq: int
    now_ns: int
    dt_ns: int
    shafts_enc: tuple[int, int, int, int]
    grip: bool
    local_shafts: bool = False


@dataclass(frozen=True, slots=True)
class MechState:
    """Mechanics → master: per axis (dog, limit_min, limit_max), the gripper sensor, how many
    boxes have been put down so far, and per axis the band [lo, hi) of shaft positions (enc)
    inside which no switch changes (emulator/mechanics/robot.py `switch_bands`): while every
    shaft stays in its band and the gripper command equals the sensor, the next MechState is
    this one again, so the master need not wait for it (docs/services.md, "Each interval").
    While the gripper is timing a command, `quiet`: for that many more intervals of this
    length and that command (every shaft in its band), the MechState stays this one."""

    seq: int
    switches: tuple[tuple[bool, bool, bool], ...]
    gripper_closed: bool
    placed: int
    bands: tuple[tuple[int, int], ...] = ((I64_MIN, I64_MAX),) * 4
    quiet: int = 0


@dataclass(frozen=True, slots=True)
class SnapshotRequest:
    """Master → station: send your devices' state (between intervals)."""


@dataclass(frozen=True, slots=True)
class SnapshotReply:
    """Station → master: the devices' snapshots as JSON text (UTF-8)."""

    json_text: str


Frame = (
    Hello
    | Welcome
    | Refuse
    | DriveInterval
    | DriveState
    | MechInterval
    | MechState
    | SnapshotRequest
    | SnapshotReply
)

T_HELLO, T_WELCOME, T_REFUSE = 0x01, 0x02, 0x03
T_DRIVE_INTERVAL, T_DRIVE_STATE = 0x10, 0x11
T_MECH_INTERVAL, T_MECH_STATE = 0x20, 0x21
T_SNAPSHOT_REQUEST, T_SNAPSHOT_REPLY = 0x30, 0x31

_HEAD = struct.Struct(">IB")  # length of what follows (type + body), type
_HELLO = struct.Struct(">HB")  # version, device bits (b0-b3 drives x, y, z, w; b4 mechanics)
_WELCOME = struct.Struct(">HQ4q")  # version, now_ns, four shafts
_DRIVE_INTERVAL = struct.Struct(">BIQIBIIB")  # axis, seq, now, dt, terminals, pp, np, levels
_DRIVE_STATE = struct.Struct(">BIBqHHqqi")  # axis, seq, outputs, position_enc, promise
_MECH_INTERVAL = struct.Struct(">IQI4qB")  # seq, now, dt, shafts, flags (b0 grip, b1 local)
_MECH_STATE = struct.Struct(">IHBI8qH")  # seq, switches, gripper_closed, placed, bands, quiet
_FIXED = {
    T_HELLO: _HELLO.size,
    T_WELCOME: _WELCOME.size,
    T_DRIVE_INTERVAL: _DRIVE_INTERVAL.size,
    T_DRIVE_STATE: _DRIVE_STATE.size,
    T_MECH_INTERVAL: _MECH_INTERVAL.size,
    T_MECH_STATE: _MECH_STATE.size,
    T_SNAPSHOT_REQUEST: 0,
}
_VARIABLE = (T_REFUSE, T_SNAPSHOT_REPLY)


def _bits(flags: tuple[bool, ...]) -> int:
    """Bit i set where flags[i] is true (b0 first)."""
    value = 0
    for i, f in enumerate(flags):
        if f:
            value |= 1 << i
    return value


def _flags(value: int, n: int) -> tuple[bool, ...]:
    return tuple(bool(value >> i & 1) for i in range(n))


# Lookup tables for the per-interval frames (bits <-> flag tuples; built once).
_TERMINALS = tuple(_flags(v, 6) for v in range(64))
_OUTPUTS = tuple(_flags(v, 4) for v in range(16))
_TERMINAL_BITS = {f: v for v, f in enumerate(_TERMINALS)}
_OUTPUT_BITS = {f: v for v, f in enumerate(_OUTPUTS)}
_SWITCHES = tuple(
    tuple(
        (bool(v >> 3 * k & 1), bool(v >> 3 * k + 1 & 1), bool(v >> 3 * k + 2 & 1)) for k in range(4)
    )
    for v in range(1 << 12)
)
_SWITCH_BITS = {f: v for v, f in enumerate(_SWITCHES)}


# The two frames of every interval and drive, packed head and body in one call.
_DRIVE_INTERVAL_FRAME = struct.Struct(">IB" + _DRIVE_INTERVAL.format[1:])
_DRIVE_STATE_FRAME = struct.Struct(">IB" + _DRIVE_STATE.format[1:])


def drive_interval_bytes(
    axis: int,
    seq: int,
    now_ns: int,
    dt_ns: int,
    terminals: tuple[bool, ...],
    pp: LineSignal,
    np: LineSignal,
) -> bytes:
    """encode(DriveInterval(...)) without building the frame object (the per-interval path)."""
    return _DRIVE_INTERVAL_FRAME.pack(
        _DRIVE_INTERVAL.size + 1, T_DRIVE_INTERVAL, axis, seq, now_ns, dt_ns,
        _TERMINAL_BITS[terminals], pp.pulses, np.pulses,
        pp.level | np.level << 1 | (pp.zero_stop or np.zero_stop) << 2,
    )  # fmt: skip


def drive_state_bytes(
    axis: int,
    seq: int,
    outputs: tuple[bool, bool, bool, bool],
    position_enc: int,
    rest: bool,
    promise: tuple[int, int, int, int, int] = (0, 0, 0, 0, 0),
) -> bytes:
    """encode(DriveState(...)) without building the frame object (the per-interval path);
    promise: (quiet, cap, lo, hi, step)."""
    bits = _OUTPUT_BITS[outputs] | rest << 4
    return _DRIVE_STATE_FRAME.pack(
        _DRIVE_STATE.size + 1, T_DRIVE_STATE, axis, seq, bits, position_enc, *promise
    )


def encode(frame: Frame) -> bytes:
    """The frame's bytes, length prefix included."""
    if isinstance(frame, DriveInterval):
        f = frame
        return drive_interval_bytes(f.axis, f.seq, f.now_ns, f.dt_ns, f.terminals, f.pp, f.np)
    if isinstance(frame, DriveState):
        f2 = frame
        promise = (f2.quiet, f2.cap, f2.lo, f2.hi, f2.step)
        return drive_state_bytes(f2.axis, f2.seq, f2.outputs, f2.position_enc, f2.rest, promise)
    if isinstance(frame, MechInterval):
        body = _MECH_INTERVAL.pack(
            frame.seq,
            frame.now_ns,
            frame.dt_ns,
            *frame.shafts_enc,
            frame.grip | frame.local_shafts << 1,
        )
        kind = T_MECH_INTERVAL
    elif isinstance(frame, MechState):
        switches = _SWITCH_BITS[frame.switches]
        bands = [v for band in frame.bands for v in band]
        body = _MECH_STATE.pack(
            frame.seq, switches, frame.gripper_closed, frame.placed, *bands, frame.quiet
        )
        kind = T_MECH_STATE
    elif isinstance(frame, Hello):
        unknown = set(frame.devices) - set(DEVICES)
        if unknown or not frame.devices:
            raise FieldLinkError(f"hello: devices {frame.devices} (known: {', '.join(DEVICES)})")
        bits = _bits(tuple(d in frame.devices for d in DEVICES))
        body, kind = _HELLO.pack(frame.version, bits), T_HELLO
    elif isinstance(frame, Welcome):
        body, kind = _WELCOME.pack(frame.version, frame.now_ns, *frame.shafts_enc), T_WELCOME
    elif isinstance(frame, Refuse):
        body, kind = frame.reason.encode("utf-8"), T_REFUSE
    elif isinstance(frame, SnapshotRequest):
        body, kind = b"", T_SNAPSHOT_REQUEST
    else:
        body, kind = frame.json_text.encode("utf-8"), T_SNAPSHOT_REPLY
    return _HEAD.pack(len(body) + 1, kind) + body


def decode_body(kind: int, body: bytes) -> Frame:
    """One frame from its type and body (the length already checked)."""
    if kind == T_DRIVE_INTERVAL:
        axis, seq, now, dt, term, pp, np, levels = _DRIVE_INTERVAL.unpack(body)
        return DriveInterval(
            axis,
            seq,
            now,
            dt,
            _TERMINALS[term],
            LineSignal(pp, bool(levels & 1), levels >> 2 & 3),
            LineSignal(np, bool(levels & 2), levels >> 2 & 3),
        )
    if kind == T_DRIVE_STATE:
        axis, seq, outs, pos, quiet, cap, lo, hi, step = _DRIVE_STATE.unpack(body)
        if outs >> 5:
            raise FieldLinkError(f"drive state: output bits 0x{outs:02x} (b0-b4)")
        if quiet and not lo <= pos <= hi:
            raise FieldLinkError(f"drive state: shaft {pos} outside its promise [{lo}, {hi}]")
        outputs = _OUTPUTS[outs & 15]
        return DriveState(axis, seq, outputs, pos, bool(outs & 16), quiet, cap, lo, hi, step)
    if kind == T_MECH_INTERVAL:
        seq, now, dt, x, y, z, w, flags = _MECH_INTERVAL.unpack(body)
        return MechInterval(seq, now, dt, (x, y, z, w), bool(flags & 1), bool(flags & 2))
    if kind == T_MECH_STATE:
        seq, sw, closed, placed, *b, quiet = _MECH_STATE.unpack(body)
        bands = ((b[0], b[1]), (b[2], b[3]), (b[4], b[5]), (b[6], b[7]))
        return MechState(seq, _SWITCHES[sw], bool(closed), placed, bands, quiet)
    if kind == T_HELLO:
        version, bits = _HELLO.unpack(body)
        if bits >> len(DEVICES) or not bits:
            raise FieldLinkError(f"hello: device bits 0x{bits:02x} (b0-b4: {', '.join(DEVICES)})")
        return Hello(version, tuple(d for i, d in enumerate(DEVICES) if bits >> i & 1))
    if kind == T_WELCOME:
        version, now, x, y, z, w = _WELCOME.unpack(body)
        return Welcome(version, now, (x, y, z, w))
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FieldLinkError(f"frame type 0x{kind:02x}: text is not UTF-8 ({exc})") from None
    if kind == T_REFUSE:
        return Refuse(text)
    if kind == T_SNAPSHOT_REPLY:
        return SnapshotReply(text)
    return SnapshotRequest()


class FrameReader:
    """Bytes in (any split), complete frames out; a malformed frame raises FieldLinkError
    naming its type, length and the rule (the connection must then be closed)."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[Frame]:
        """Append `data`; return every frame now complete (possibly none)."""
        buf = self._buf
        buf += data
        frames: list[Frame] = []
        pos = 0
        size = len(buf)
        while size - pos >= 5:
            length, kind = _HEAD.unpack_from(buf, pos)
            if not 1 <= length <= MAX_FRAME_BYTES:
                raise FieldLinkError(f"frame length {length}: must be 1-{MAX_FRAME_BYTES}")
            fixed = _FIXED.get(kind)
            if fixed is None and kind not in _VARIABLE:
                raise FieldLinkError(f"frame type 0x{kind:02x}: unknown (length {length})")
            if fixed is not None and length != fixed + 1:
                raise FieldLinkError(
                    f"frame type 0x{kind:02x}: length {length}, must be {fixed + 1}"
                )
            if size - pos < 4 + length:
                break
            frames.append(decode_body(kind, bytes(buf[pos + 5 : pos + 4 + length])))
            pos += 4 + length
        if pos:
            del buf[:pos]
        return frames

    @property
    def pending_bytes(self) -> int:
        """Bytes of an incomplete frame held back."""
        return len(self._buf)


def check_version(hello_version: int, *, ours: int = VERSION, peer: str = "station") -> None:
    """Refuse a peer whose link version is not ours, naming both."""
    if hello_version != ours:
        raise FieldLinkError(
            f"field link version mismatch: {peer} speaks version {hello_version}, "
            f"this side speaks version {ours}"
        )
