"""The field link's frame codec, from byte fixtures (no socket).

Expected bytes are written out by hand from the layout in docs/services.md: a 4-byte
big-endian length of what follows, the type byte, the body (big-endian struct fields).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from emulator.cell.wiring import INPUT_SIGNALS, OUTPUT_SIGNALS
from emulator.signals import ZERO_STOP_CLEAR, LineSignal
from protocols.fieldlink import (
    VERSION,
    DriveInterval,
    DriveState,
    FieldLinkError,
    FrameReader,
    Hello,
    MechInterval,
    MechState,
    Refuse,
    SnapshotReply,
    SnapshotRequest,
    Welcome,
    check_version,
    encode,
)
from protocols.fieldlink_lines import LINES, lines_table

DOCS = Path(__file__).resolve().parents[2] / "docs" / "services.md"

# DriveInterval: axis 2 (z), seq 7, now 3 ms, dt 1 ms, SON+LSP+LSN+EM2 (0b001111),
# PP 42 pulses resting OFF, NP 0 pulses resting ON (sign: forward).
DRIVE_INTERVAL = DriveInterval(
    2,
    7,
    3_000_000,
    1_000_000,
    (True, True, True, True, False, False),
    LineSignal(42, False),
    LineSignal(0, True),
)
DRIVE_INTERVAL_HEX = (
    "0000001c"
    "10"  # length 28 (type + 27-byte body), type 0x10
    "02"
    "00000007"
    "00000000002dc6c0"
    "000f4240"  # axis, seq, now_ns, dt_ns
    "0f"
    "0000002a"
    "00000000"
    "02"  # terminals, pp pulses, np pulses, levels (b1 = NP)
)
# DriveState: axis 0, seq 7, OP off, INP on, ALM on (no alarm), RD on; shaft -5 enc; the
# promise: 12 more intervals with at most 79 pulses each, the shaft inside [-9, 40] and at
# most 4 enc further up per interval.
DRIVE_STATE = DriveState(0, 7, (False, True, True, True), -5, False, 12, 79, -9, 40, 4)
DRIVE_STATE_HEX = (
    "0000002711"  # length 39 (type + 38-byte body), type 0x11
    "00" "00000007" "0e" "fffffffffffffffb"  # axis, seq, outputs, position_enc
    "000c" "004f" "fffffffffffffff7" "0000000000000028" "00000004"  # quiet, cap, lo, hi, step
)  # fmt: skip


def test_drive_interval_encodes_to_the_documented_bytes_and_back() -> None:
    assert encode(DRIVE_INTERVAL).hex() == DRIVE_INTERVAL_HEX
    assert FrameReader().feed(bytes.fromhex(DRIVE_INTERVAL_HEX)) == [DRIVE_INTERVAL]


def test_a_zero_stop_rides_in_levels_bits_2_and_3() -> None:
    # an armed DSZR's line with the clear signal (zero stop 2): levels = b1 (NP ON) | 2 << 2
    frame = DriveInterval(
        0,
        8,
        4_000_000,
        1_000_000,
        (True, True, True, True, False, False),
        LineSignal(1, False, ZERO_STOP_CLEAR),
        LineSignal(0, True, ZERO_STOP_CLEAR),
    )
    data = encode(frame)
    assert data.hex()[-2:] == "0a"
    assert FrameReader().feed(data) == [frame]


def test_drive_state_encodes_to_the_documented_bytes_and_back() -> None:
    assert encode(DRIVE_STATE).hex() == DRIVE_STATE_HEX
    assert FrameReader().feed(bytes.fromhex(DRIVE_STATE_HEX)) == [DRIVE_STATE]


def test_a_promise_whose_range_leaves_out_the_shaft_is_a_broken_frame() -> None:
    raw = DRIVE_STATE_HEX.replace("fffffffffffffff7", "fffffffffffffffc")  # lo -4 > -5
    message = r"drive state: shaft -5 outside its promise \[-4, 40\]"
    with pytest.raises(FieldLinkError, match=message):
        FrameReader().feed(bytes.fromhex(raw))


def test_drive_state_carries_rest_in_bit_4_of_the_outputs() -> None:
    rest = DriveState(0, 7, (False, True, True, True), -5, True, 12, 79, -9, 40, 4)
    raw = DRIVE_STATE_HEX.replace("070e", "071e")  # outputs 0x0e | b4
    assert encode(rest).hex() == raw
    assert FrameReader().feed(bytes.fromhex(raw)) == [rest]
    with pytest.raises(FieldLinkError, match=r"drive state: output bits 0x2e \(b0-b4\)"):
        FrameReader().feed(bytes.fromhex(DRIVE_STATE_HEX.replace("070e", "072e")))


def test_mechanics_frames_pack_switches_three_bits_per_axis() -> None:
    # x: DOG on; y: min limit; z: nothing; w: max limit → bits 0, 4, 11 → 0x0811; the bands
    # x [-5, 7), y [open, 100), z [0, open), w [-1, 1) (an open end is the i64's end)
    switches = ((True, False, False), (False, True, False), (False,) * 3, (False, False, True))
    bands = ((-5, 7), (-(1 << 63), 100), (0, (1 << 63) - 1), (-1, 1))
    state = MechState(9, switches, True, 3, bands, quiet=140)  # the gripper: 140 more intervals
    assert encode(state).hex() == (
        "0000004e21"  # length 78 (type + 77-byte body), type 0x21
        "00000009" "0811" "01" "00000003"  # seq, switches, gripper closed, placed
        "fffffffffffffffb" "0000000000000007"
        "8000000000000000" "0000000000000064"
        "0000000000000000" "7fffffffffffffff"
        "ffffffffffffffff" "0000000000000001"
        "008c"  # quiet
    )  # fmt: skip
    interval = MechInterval(9, 0, 1_000_000, (1, -1, 0, 2), True, True)
    raw = encode(interval)
    assert raw[-1] == 0b11  # grip b0, local shafts b1
    assert FrameReader().feed(raw + encode(state)) == [interval, state]


def test_frames_split_anywhere_come_out_whole_and_in_order() -> None:
    frames = [
        Hello(VERSION, ("y", "mechanics")),
        Welcome(VERSION, 5, (1, 2, 3, 4)),
        DRIVE_INTERVAL,
        DRIVE_STATE,
        SnapshotRequest(),
        SnapshotReply('{"drives": {}}'),
        Refuse("version mismatch ünïcode"),
    ]
    blob = b"".join(encode(f) for f in frames)
    for cut in range(1, len(blob)):
        reader = FrameReader()
        got = reader.feed(blob[:cut]) + reader.feed(blob[cut:])
        assert got == frames, cut
        assert reader.pending_bytes == 0


def test_hello_carries_the_devices_as_bits() -> None:
    assert encode(Hello(1, ("x", "w", "mechanics"))).hex() == "0000000401000119"


@pytest.mark.parametrize(
    ("hex_bytes", "message"),
    [
        ("0000000010", "frame length 0: must be 1-"),
        ("ffffffff10", "frame length 4294967295"),
        ("000000027f00", "frame type 0x7f: unknown (length 2)"),
        ("00000003110000", "frame type 0x11: length 3, must be 39"),
        ("0000000401000100", "hello: device bits 0x00"),
        ("0000000401000120", "hello: device bits 0x20"),
        ("0000000203ff", "frame type 0x03: text is not UTF-8"),
    ],
)
def test_a_malformed_frame_is_refused_naming_the_rule(hex_bytes: str, message: str) -> None:
    with pytest.raises(FieldLinkError, match=message.replace("(", r"\(").replace(")", r"\)")):
        FrameReader().feed(bytes.fromhex(hex_bytes))


def test_an_incomplete_frame_waits_for_more_bytes() -> None:
    reader = FrameReader()
    assert reader.feed(bytes.fromhex(DRIVE_STATE_HEX)[:-1]) == []
    assert reader.pending_bytes == 42  # all 43 bytes but the last


def test_a_version_mismatch_names_both_versions() -> None:
    with pytest.raises(
        FieldLinkError, match="station speaks version 2, this side speaks version 1"
    ):
        check_version(2, ours=1)


def test_every_line_names_a_signal_of_the_wiring_table() -> None:
    known = set(INPUT_SIGNALS) | set(OUTPUT_SIGNALS)
    named = {
        sig.replace("{a}", a)
        for line in LINES
        for sig in line.signal.split(", ")
        if sig != "-"
        for a in "xyzw"
    }
    # every per-axis drive output and switch the PLC reads is carried by some line
    for needed in (
        "x_inp",
        "w_alm",
        "servo_ready",
        "z_zero",
        "y_dog",
        "gripper_closed",
        "servo_on",
        "drive_reset",
        "y_clear",
        "z_pulse",
        "x_sign",
        "gripper",
    ):
        assert needed in named & known


def test_the_docs_show_the_lines_table() -> None:
    assert lines_table() in DOCS.read_text(encoding="utf-8")
