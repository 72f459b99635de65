"""Issue 9's defects over real Modbus TCP, against `palletizer emulator` in a subprocess: the
status a SCADA reads is true after the first operation, a refusal stops nothing, a frequency-0
axis that was asked to move is refused; and the register map's mbpoll and pymodbus forms read
and write the 32-bit values as the page says.

Addresses are the register map's (docs/register-map.md): coils M11 cmd_move, M14 cmd_reset;
D20-D21 status bits (bit n = M(10 + n): M22 st_moving = bit 12, M23 st_move_done = bit 13,
M11 = bit 1, M14 = bit 4), D30 alarm bits, D100-D107 targets, D110-D117 current values,
D200-D207 frequencies.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from collections.abc import Iterator

import pytest
from pyModbusTCP.utils import long_list_to_word

from protocols import contract_doc
from tests.helpers.e2e import Emulator, ModbusProbe, hmi, running_emulator

CMD_MOVE_M, CMD_RESET_M = 11, 14
BIT_MOVE_TAKEN, BIT_RESET_TAKEN = 1 << 1, 1 << 4  # M11, M14 in D20
BIT_MOVING = 1 << 12  # M22
BIT_DONE = 1 << 13  # M23
BUSY_BIT, FREQ_0_BIT = 1 << 9, 1 << 10
Y_RES_COIL = 0x3300 + 0o14  # Y014, RES to the drives (docs/modbus.md: Y n at 0x3300 + n)
HANG_GUARD_S = 30.0  # only so that a broken build fails instead of hanging


def s32(lo: int, hi: int) -> int:
    v = lo | hi << 16
    return v - (1 << 32) if v & 1 << 31 else v


class Poll:
    """One D20-D117 read (one scan): status bits, D30 and the four current values."""

    def __init__(self, words: list[int]) -> None:
        self.status = words[0] | words[1] << 16
        self.alarm = words[30 - 20]
        self.positions = tuple(s32(words[i], words[i + 1]) for i in range(90, 98, 2))

    @property
    def finished(self) -> bool:
        return not self.status & BIT_MOVE_TAKEN and bool(self.status & BIT_DONE)


def poll(probe: ModbusProbe) -> Poll:
    return Poll(probe.words(20, 98))


def start_move(probe: ModbusProbe, target: tuple[int, ...], freqs_hz: tuple[int, ...]) -> None:
    c = probe.client
    assert c.write_multiple_registers(100, long_list_to_word(list(target), big_endian=False))
    assert c.write_multiple_registers(200, long_list_to_word(list(freqs_hz), big_endian=False))
    probe.set_coil(CMD_MOVE_M, True)


def until(probe: ModbusProbe, done: object) -> tuple[Poll, list[Poll]]:
    """Poll until done(p); returns the last poll and all of them."""
    seen: list[Poll] = []
    deadline = time.monotonic() + HANG_GUARD_S
    while time.monotonic() < deadline:
        p = poll(probe)
        seen.append(p)
        if done(p):  # type: ignore[operator]
            return p, seen
    pytest.fail("the emulator did not get there")


@pytest.fixture(scope="module")
def homed() -> Iterator[Emulator]:
    """One emulator, homed once (homing is the slow part); each test starts with a reset, so
    it needs only "homed, no alarm" and leaves the cell homed."""
    with running_emulator() as emu:
        assert hmi(emu.port, "home").returncode == 0
        yield emu


@pytest.fixture
def emu(homed: Emulator) -> Emulator:
    with ModbusProbe(homed) as probe:
        probe.set_coil(CMD_RESET_M, True)
        until(probe, lambda p: not p.status & BIT_RESET_TAKEN)
        # the reset runs 200 ms (RES on Y014) and clears D30 at its end: wait for that
        deadline = time.monotonic() + HANG_GUARD_S
        while probe.client.read_coils(Y_RES_COIL, 1) != [False]:
            assert time.monotonic() < deadline, "the reset did not end"
        assert poll(probe).alarm == 0
    return homed


def test_a_second_homing_after_a_wrist_move_homes_the_wrist(emu: Emulator) -> None:
    moved = hmi(emu.port, "move", "0", "0", "0", "-20000")
    assert moved.stdout.strip() == "arrived at (0, 0, 0, -20000)", moved.stderr
    again = hmi(emu.port, "home")
    assert again.returncode == 0, again.stderr
    assert again.stdout.strip() == "homed; positions (pls): (0, 0, 0, 0)"
    with ModbusProbe(emu) as probe:
        assert probe.s32(116) == 0  # D116-D117: the 1PG's current address


def test_a_second_wrist_only_move_is_done_at_its_target(emu: Emulator) -> None:
    assert hmi(emu.port, "move", "0", "0", "0", "-20000").returncode == 0
    with ModbusProbe(emu) as probe:
        start_move(probe, (0, 0, 0, 20_000), (0, 0, 0, 50_000))
        last, seen = until(probe, lambda p: p.finished)
        assert last.positions == (0, 0, 0, 20_000) and last.alarm == 0
        assert any(p.status & BIT_MOVING for p in seen)


def test_a_double_click_is_refused_with_bit_9_and_the_move_goes_on(emu: Emulator) -> None:
    with ModbusProbe(emu) as probe:
        _, y, z, w = poll(probe).positions
        start_move(probe, (200_000, y, z, w), (100_000, 0, 0, 0))  # 2 s of virtual time
        until(probe, lambda p: p.status & BIT_MOVING)
        probe.set_coil(CMD_MOVE_M, True)  # the second click
        refused, _ = until(probe, lambda p: p.alarm)
        assert refused.alarm == BUSY_BIT and refused.status & BIT_MOVING
        last, _ = until(probe, lambda p: p.finished)
        assert last.positions == (200_000, y, z, w)
        assert last.alarm == BUSY_BIT  # still visible after the move


def test_a_frequency_0_axis_asked_to_move_is_refused_with_bit_10(emu: Emulator) -> None:
    with ModbusProbe(emu) as probe:
        before = poll(probe).positions
        x, y, z, w = before
        start_move(probe, (x + 5_000, y, z, w), (0, 0, 0, 0))
        refused, _ = until(probe, lambda p: not p.status & BIT_MOVE_TAKEN)
        time.sleep(0.2)  # wall time only: the emulator would have started by now
        after = poll(probe)
        assert refused.alarm == after.alarm == FREQ_0_BIT
        assert not after.status & (BIT_MOVING | BIT_DONE)
        assert after.positions == before
    status = hmi(emu.port, "status")
    assert "alarms: move refused: an axis with frequency 0 is not at its target" in (
        status.stdout.splitlines()
    )


def test_the_register_maps_mbpoll_and_pymodbus_forms_read_signed_32_bit_values(
    emu: Emulator,
) -> None:
    if shutil.which("mbpoll") is None:
        pytest.fail("mbpoll (Debian package) is not installed: scripts/test installs it")
    moved = hmi(emu.port, "move", "2000", "1001", "-3000")  # w follows y: -601
    assert moved.stdout.strip() == "arrived at (2000, 1001, -3000, -601)"
    cmd = contract_doc.mbpoll_read_positions(emu.host, emu.port)
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=15, check=True).stdout
    values = [ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("[")]
    assert values == ["2000", "1001", "-3000", "-601"], out
    scope: dict[str, object] = {}
    exec(contract_doc.pymodbus_snippet(emu.host, emu.port), scope)  # the page's own text
    assert (scope["x"], scope["y"], scope["z"], scope["w"]) == (2000, 1001, -3000, -601)
    with ModbusProbe(emu) as probe:
        assert probe.s32(106) == contract_doc.EXAMPLE  # the target it wrote, D106-D107
        assert probe.words(106, 2) == [contract_doc.EXAMPLE & 0xFFFF, 0xFFFF]
