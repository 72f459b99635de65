"""RUN/STOP, program loading, power cycle and snapshot/restore determinism."""

from __future__ import annotations

import pytest

from cellspec.errors import ProgramError, StateError
from emulator.plc.cpu import FX3UCpu

MS = 1_000_000


def test_cannot_run_without_a_valid_program() -> None:
    cpu = FX3UCpu()
    with pytest.raises(StateError):
        cpu.run()
    with pytest.raises(ProgramError):
        cpu.load_program("LD X0\nOUT X1\n")
    with pytest.raises(StateError):
        cpu.run()
    assert not cpu.running


def test_rejected_program_leaves_previous_program_and_run_state() -> None:
    cpu = FX3UCpu()
    cpu.load_program("LD X0\nOUT Y0\n")
    cpu.run()
    with pytest.raises(ProgramError) as info:
        cpu.load_program("LD X0\nBOGUS Y0\n", file="bad.il")
    assert info.value.file == "bad.il" and info.value.line == 2
    assert cpu.running
    cpu.memory.x[0] = 1
    cpu.scan(0, MS)
    assert cpu.memory.y[0] == 1  # still the old program


def test_load_in_run_replaces_program_from_next_scan() -> None:
    cpu = FX3UCpu()
    cpu.load_program("LD X0\nOUT Y0\n")
    cpu.run()
    cpu.memory.x[0] = 1
    cpu.scan(0, MS)
    cpu.load_program("LD X0\nOUT Y1\n")
    cpu.scan(MS, MS)
    assert cpu.running and cpu.memory.y[1] == 1


def test_stop_turns_outputs_off_and_clears_general_d_unless_m8033() -> None:
    cpu = FX3UCpu()
    cpu.load_program("LD M8000\nOUT Y0\nMOV K7 D10\nMOV K8 D300\nOUT M5\nOUT M600\n")
    cpu.run()
    cpu.scan(0, MS)
    cpu.stop()
    mem = cpu.memory
    assert mem.y[0] == 0 and mem.m[8000] == 0
    assert mem.d[10] == 0 and mem.d[300] == 8  # D300 is latched (D200-D7999)
    assert mem.m[5] == 0 and mem.m[600] == 1
    cpu.scan(MS, MS)  # STOP scans still serve END, with Y off
    assert mem.y[0] == 0
    mem.m[8033] = 1
    cpu.run()
    cpu.scan(2 * MS, MS)
    cpu.stop()
    assert mem.y[0] == 0 and mem.d[10] == 7 and mem.m[5] == 1


def test_power_cycle_keeps_latched_ranges_and_clears_general_ones() -> None:
    text = (
        "LD M8000\nMOV K1 D100\nMOV K2 D300\nOUT M10\nOUT M600\nSET S5\nSET S1500\n"
        "OUT T0 K0\nOUT T250 K0\nMOV K3 R5\nOUT Y0\nLD X0\nOUT C5 K1\nOUT C150 K1\n"
        "LD M8002\nOUT M20\n"
    )
    cpu = FX3UCpu()
    cpu.load_program(text)
    cpu.run()
    mem = cpu.memory
    mem.x[0] = 1
    cpu.scan(0, MS)
    cpu.scan(MS, MS)
    assert (mem.cs[5], mem.cs[150], mem.ts[0], mem.ts[250]) == (1, 1, 1, 1)
    cpu.power_off()
    assert not cpu.running and not cpu.powered
    with pytest.raises(StateError):
        cpu.scan(2 * MS, MS)
    assert (mem.d[100], mem.d[300]) == (0, 2)
    assert (mem.m[10], mem.m[600]) == (0, 1)
    assert (mem.s[5], mem.s[1500]) == (0, 1)
    assert (mem.cs[5], mem.cs[150], mem.cn16[150]) == (0, 1, 1)
    assert (mem.ts[0], mem.ts[250]) == (0, 1)  # T250 is a battery-backed retentive timer
    assert mem.r[5] == 3 and mem.x[0] == 0 and mem.y[0] == 0
    cpu.power_on()
    assert cpu.running and mem.d[8000] == 200 and mem.get_s32("D", 8343) == 100_000
    assert mem.m[20] == 0
    cpu.scan(3 * MS, MS)
    assert mem.m[20] == 1  # M8002 was ON in the first scan after power-on


def test_scan_refuses_time_going_backwards_without_changing_state() -> None:
    cpu = FX3UCpu()
    cpu.load_program("LD M8000\nOUT T0 K5\n")
    cpu.run()
    cpu.scan(10 * MS, MS)
    before = cpu.snapshot()
    with pytest.raises(StateError):
        cpu.scan(5 * MS, MS)
    assert cpu.snapshot() == before


PROGRAM = """
LD X0
OR M0
ANI X1
OUT M0
LD M0
OUT T0 K3
LD M8013
OUT T250 K15
LDP M8012
OUT C0 K7
LD X2
OUT C200 K40
LDF X2
INCP D10
LD T0
PLS M1
LD M1
SET M7
LD M8000
DADD D20 D10 D20
LD>= D10 K5
OUT Y0
LD X3
DDRVA D100 D200 Y000 M100
"""


class _Port:
    """Answers each energized call by how many came before (so the trace depends on every
    call that reached it), an idle one with nothing, as the port rule asks."""

    def __init__(self) -> None:
        self.n = 0

    def execute(self, key: int, request: object, energized: bool) -> object:
        from emulator.plc.ports import PositioningResult

        if not energized:
            return PositioningResult()
        self.n += 1
        return PositioningResult(complete=self.n % 3 == 0, direction=self.n % 2 == 0)


def _inputs(i: int) -> tuple[int, int, int, int]:
    # a deterministic, irregular input pattern
    return ((i * 7) % 11 < 3, (i * 5) % 13 == 0, (i // 17) % 2, (i // 29) % 2)


def _run(cpu: FX3UCpu, start: int, n: int) -> list[bytes]:
    trace = []
    for i in range(start, start + n):
        cpu.memory.x[0:4] = bytes(int(v) for v in _inputs(i))
        cpu.scan(i * 3 * MS + 12345, 3 * MS)
        mem = cpu.memory
        trace.append(
            bytes(mem.m[0:8])
            + bytes(mem.y[0:8])
            + mem.d[0:32].tobytes()
            + mem.tn[0:256].tobytes()
            + bytes(mem.ts[0:256])
        )
    return trace


def test_snapshot_restore_then_n_scans_is_bit_identical() -> None:
    text = PROGRAM
    cpu = FX3UCpu(positioning=_Port())  # type: ignore[arg-type]
    cpu.load_program(text)
    cpu.run()
    _run(cpu, 0, 400)
    snap = cpu.snapshot()
    port_n = cpu.positioning.n  # type: ignore[union-attr]
    straight = _run(cpu, 400, 600)
    final = cpu.snapshot()
    cpu.restore(snap)
    cpu.positioning.n = port_n  # type: ignore[union-attr]  # the port's own state, restored
    assert _run(cpu, 400, 600) == straight
    assert cpu.snapshot() == final
    # a fresh CPU restored from the snapshot reproduces it too (the snapshot is self-contained)
    other = FX3UCpu(positioning=_Port())  # type: ignore[arg-type]
    other.restore(snap)
    other.positioning.n = port_n  # type: ignore[union-attr]
    assert _run(other, 400, 600) == straight
    assert other.snapshot() == final
