"""Positioning instructions and FROM/TO through small in-test ports."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from cellspec.devices import DeviceRef
from cellspec.errors import StateError
from emulator.plc.cpu import FX3UCpu
from emulator.plc.ports import PositioningRequest, PositioningResult
from tests.helpers.bfm import BfmUnit

MS = 1_000_000


@dataclass
class RecordingPort:
    """Records every execute() call; answers `result` to an energized call and, as the port
    rule asks, PositioningResult() to one that is not."""

    result: PositioningResult = field(default_factory=PositioningResult)
    calls: list[tuple[int, PositioningRequest, bool]] = field(default_factory=list)

    def execute(self, key: int, request: PositioningRequest, energized: bool) -> PositioningResult:
        self.calls.append((key, request, energized))
        return self.result if energized else PositioningResult()


def make(text: str, **kw: object) -> FX3UCpu:
    cpu = FX3UCpu(**kw)  # type: ignore[arg-type]
    cpu.load_program(text, file="p.il")
    cpu.run()
    return cpu


PROG = (
    "LD X0\n"  # index 0
    "DDRVA D100 D200 Y000 M100\n"  # index 1
    "LD M8029\n"
    "OUT M0\n"
    "LD M8329\n"
    "OUT M1\n"
    "LD X1\n"
    "DSZR X000 X001 Y002 M200\n"  # index 7
    "LD X2\n"
    "DPLSY D0 D10 Y001\n"  # index 9
    "LD X3\n"
    "PLSV D20 Y001 M5\n"  # index 11
    "LD X4\n"
    "DDRVI D30 D32 Y000 Y010\n"  # index 13
)


def test_execute_called_in_program_order_and_idle_calls_skipped() -> None:
    port = RecordingPort()
    cpu = make(PROG, positioning=port)
    mem = cpu.memory
    mem.set_s32("D", 100, -225)
    mem.set_s32("D", 200, 50_000)
    mem.set_s32("D", 0, 1000)
    mem.set_s32("D", 10, 0)
    mem.d[20] = (-500) & 0xFFFF
    mem.set_s32("D", 30, 70_000)
    mem.set_s32("D", 32, 100_000)
    mem.x[1] = 1  # DSZR drive (X1 is also its zero-signal operand: only a reference)
    reqs = {}
    seen = []
    for scan, x0 in enumerate((0, 1, 1, 0, 0)):
        mem.x[0] = x0
        port.calls.clear()
        cpu.scan(scan * MS, MS)
        seen.append([(key, energized) for key, _, energized in port.calls])
        reqs.update({key: req for key, req, _ in port.calls})
    assert seen == [
        [(1, False), (7, True), (9, False), (11, False), (13, False)],  # first scan: all asked
        [(1, True), (7, True)],  # the idle ones (not energized twice in a row) are skipped
        [(1, True), (7, True)],
        [(1, False), (7, True)],  # DDRVA's falling edge reaches the port
        [(7, True)],
    ]
    assert reqs[1] == PositioningRequest("DDRVA", 0, frequency_hz=50_000, pulses=-225)
    assert reqs[7] == PositioningRequest("DSZR", 2, dog=DeviceRef("X", 0), zero=DeviceRef("X", 1))
    assert reqs[9] == PositioningRequest("DPLSY", 1, frequency_hz=1000, pulses=0)
    assert reqs[11] == PositioningRequest("PLSV", 1, frequency_hz=-500)
    assert reqs[13] == PositioningRequest("DDRVI", 0, frequency_hz=100_000, pulses=70_000)
    # the bits, one per positioning instruction in program order: 1 = last call not energized
    assert cpu.snapshot()["scan_state"]["positioning_idle"] == "0100010101"


def test_results_written_to_m8029_m8329_and_direction_operand() -> None:
    port = RecordingPort(PositioningResult(complete=True, abnormal=False, direction=True))
    cpu = make(PROG, positioning=port)
    mem = cpu.memory
    mem.x[0:5] = b"\x01" * 5  # every instruction energized
    cpu.scan(0, MS)
    assert mem.m[0] == 1 and mem.m[1] == 0  # read right after DDRVA: its M8029
    assert mem.m[100] == 1 and mem.m[200] == 1 and mem.m[5] == 1 and mem.y[8] == 1
    port.result = PositioningResult(complete=False, abnormal=True, direction=False)
    cpu.scan(MS, MS)
    assert mem.m[0] == 0 and mem.m[1] == 1
    assert mem.m[100] == 0 and mem.y[8] == 0
    port.result = PositioningResult(direction=None)
    mem.m[100] = 1
    cpu.scan(2 * MS, MS)
    assert mem.m[100] == 1  # None leaves the direction operand alone


def test_no_positioning_port_is_an_operation_error_when_energized() -> None:
    cpu = make("LD X0\nDDRVA D100 D200 Y000 M100\nLD M8000\nOUT M0\n")
    cpu.scan(0, MS)
    assert cpu.memory.m[8067] == 0
    cpu.memory.x[0] = 1
    cpu.scan(MS, MS)
    assert cpu.memory.m[8067] == 1 and cpu.memory.d[8067] == 6705
    assert cpu.memory.d[8069] == 1 and cpu.memory.m[0] == 1  # step 1; later rungs still run


def test_to_and_from_words_and_pairs_low_word_first() -> None:
    unit = BfmUnit({26: 0x4321, 27: 0x0001, 28: 0x0025})
    cpu = make(
        "LD M8000\nTO K0 K3 H100 K1\nDTO K0 K17 D0 K1\nTO K0 K20 D10 K2\n"
        "FROM K0 K28 D20 K1\nDFROM K0 K26 D22 K1\nFROM K0 D30 R0 K2\n",
        units={0: unit},
    )
    mem = cpu.memory
    mem.set_s32("D", 0, 100_000)
    mem.d[10], mem.d[11] = 7, 8
    mem.d[30] = 27
    cpu.scan(0, MS)
    assert unit.writes == [(3, 0x100), (17, 34464), (18, 1), (20, 7), (21, 8)]
    assert mem.d[20] == 0x25
    assert (mem.d[22], mem.d[23]) == (0x4321, 1)
    assert mem.get_s32("D", 22) == 0x14321
    assert (mem.r[0], mem.r[1]) == (1, 0x25)  # BFM number from D30 = 27
    assert mem.m[8067] == 0


def test_missing_unit_or_refused_bfm_sets_m8067_and_skips() -> None:
    unit = BfmUnit()
    cpu = make(
        "LD X0\nFROM K3 K0 D0 K1\nLD X1\nTO K0 K40 K5 K1\nLD M8000\nMOV K9 D5\n",
        units={0: unit},
    )
    mem = cpu.memory
    mem.d[0] = 11
    mem.x[0] = 1
    cpu.scan(0, MS)
    assert (mem.m[8067], mem.d[8067], mem.d[8069]) == (1, 6705, 1)  # no unit K3, step 1
    assert mem.d[0] == 11 and mem.d[5] == 9
    mem.x[0], mem.x[1] = 0, 1
    cpu.scan(MS, MS)
    # LD X0 (step 0), FROM (1-9: 1 + 2 x 4 operands), LD X1 (10), TO (11); refused: 6708
    assert (mem.d[8069], mem.d[8067]) == (11, 6708) and unit.writes == []
    cpu.stop()
    cpu.run()
    assert mem.m[8067] == 0 and mem.m[8004] == 0  # cleared at STOP -> RUN
    cpu.units[3] = BfmUnit({0: 42})  # the dict is used by reference
    mem.x[0], mem.x[1] = 1, 0
    cpu.scan(2 * MS, MS)
    assert mem.d[0] == 42 and mem.m[8067] == 0


def _calls(cpu: FX3UCpu, port: RecordingPort, t_ms: int) -> list[tuple[int, bool]]:
    port.calls.clear()
    cpu.scan(t_ms * MS, MS)
    return [(key, energized) for key, _, energized in port.calls]


def test_skipped_idle_calls_still_write_the_nothing_result() -> None:
    port = RecordingPort(PositioningResult(complete=True, abnormal=True))
    cpu = make(PROG, positioning=port)
    mem = cpu.memory
    mem.x[1] = 1  # DSZR (index 7) energized throughout: M8029 = M8329 = 1 after it
    _calls(cpu, port, 0)
    mem.m[8029] = mem.m[8329] = 1
    assert _calls(cpu, port, 1) == [(7, True)]
    # the skipped DDRVA still wrote the "nothing" result before M0/M1 copied it
    assert (mem.m[0], mem.m[1]) == (0, 0)
    assert (mem.m[8029], mem.m[8329]) == (0, 0)  # (and so did the idle ones after DSZR)


@pytest.mark.parametrize("how", ["stop-run", "power", "load"])
def test_every_instruction_is_asked_again_after_a_reset(how: str) -> None:
    port = RecordingPort()
    cpu = make(PROG, positioning=port)
    cpu.memory.x[1] = 1
    everyone = [(1, False), (7, True), (9, False), (11, False), (13, False)]
    assert _calls(cpu, port, 0) == everyone
    assert _calls(cpu, port, 1) == [(7, True)]
    if how == "stop-run":
        cpu.stop()
        cpu.run()
    elif how == "power":
        cpu.power_off()
        cpu.power_on()
        cpu.memory.x[1] = 1  # (X is general memory: cleared)
    else:
        cpu.load_program(PROG, file="p.il")
    assert cpu.snapshot()["scan_state"]["positioning_idle"] == "0000000000"
    assert _calls(cpu, port, 5) == everyone
    assert _calls(cpu, port, 6) == [(7, True)]


def test_restore_continues_with_the_same_port_calls() -> None:
    # The idle bits are in the snapshot: a fresh CPU restored mid-run makes exactly the calls
    # the original makes from there on (no extra "first" calls, none missing).
    port = RecordingPort()
    cpu = make(PROG, positioning=port)

    def pattern(t: int) -> bytes:
        return bytes(int((t * (k + 3)) % (k + 5) < 2) for k in range(5))

    for t in range(20):
        cpu.memory.x[0:5] = pattern(t)
        _calls(cpu, port, t)
    snap = cpu.snapshot()
    other_port = RecordingPort()
    other = FX3UCpu(positioning=other_port)
    other.restore(snap)
    for t in range(20, 60):
        cpu.memory.x[0:5] = other.memory.x[0:5] = pattern(t)
        assert _calls(other, other_port, t) == _calls(cpu, port, t)
    assert other.snapshot() == cpu.snapshot()


def test_a_snapshot_without_idle_bits_restores_them_cleared() -> None:
    port = RecordingPort()
    cpu = make(PROG, positioning=port)
    _calls(cpu, port, 0)
    snap = cpu.snapshot()
    assert snap["scan_state"]["positioning_idle"] == "0101010101"
    del snap["scan_state"]["positioning_idle"]  # as written before the bits existed
    cpu.restore(snap)
    assert len(_calls(cpu, port, 1)) == 5  # every instruction asked once again
    for bad in ("01", "0101010102", "zz"):
        snap["scan_state"]["positioning_idle"] = bad
        with pytest.raises(StateError, match="scan state snapshot"):
            cpu.restore(snap)
