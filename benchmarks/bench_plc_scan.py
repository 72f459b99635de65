"""µs per FX3U scan for a ~200-instruction mixed IL program (target: ≤ ~20 µs).

Run: python benchmarks/bench_plc_scan.py
The program mixes contacts, edge contacts, ANB/ORB, MPS branches, OUT, SET/RST, timers,
counters, MOV/DMOV, CMP, ADD/DADD, INC, comparison contacts and four positioning
instructions (against a port that returns at once, so only the CPU's cost is measured).
"""

from __future__ import annotations

import time

from emulator.plc.cpu import FX3UCpu
from emulator.plc.ports import PositioningRequest, PositioningResult

_DONE = PositioningResult(complete=False, abnormal=False, direction=True)
_NOTHING = PositioningResult()


class _NullPort:
    def execute(self, key: int, request: PositioningRequest, energized: bool) -> PositioningResult:
        return _DONE if energized else _NOTHING  # (the port rule: idle calls answer nothing)


def mixed_program(groups: int = 10) -> str:
    lines: list[str] = []
    for g in range(groups):
        x = f"X{g % 8:03o}"
        lines += [
            f"LD {x}",
            f"OR M{g}",
            "ANI X010",
            f"OUT M{g}",  # self-holding rung
            f"LDP X{(g + 1) % 8:03o}",
            f"MOVP K{g} D{g}",
            f"LD M{g}",
            f"OUT T{g} K{10 + g}",
            f"LD T{g}",
            f"OUT C{g} K5",
            "LD M8000",
            "MPS",
            f"AND M{g}",
            f"OUT Y{g + 10:03o}",
            "MRD",
            f"ADD D{g} K1 D{100 + g}",
            "MPP",
            f"CMP D{100 + g} K3 M{100 + 3 * g}",
            f"LD>= D{100 + g} K2",
            f"AND M{g}",
            f"SET M{200 + g}",
        ]
    lines += [
        "LD X000",
        "LD X001",
        "AND X002",
        "ORB",
        "LD X003",
        "OR X004",
        "ANB",
        "DMOV K100000 D300",
        "LD M8000",
        "DADD D300 K1 D302",
        "INC D304",
        "LD M300",
        "DDRVA D100 D200 Y000 M100",
        "LD M301",
        "DDRVA D110 D210 Y001 M101",
        "LD M302",
        "DSZR X000 X001 Y002 M200",
        "LD M303",
        "DPLSY D0 D10 Y000",
        "END",
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    text = mixed_program()
    n_inst = sum(1 for ln in text.splitlines() if ln.strip())
    cpu = FX3UCpu(positioning=_NullPort())
    cpu.load_program(text, file="bench.il")
    cpu.run()
    scans = 20_000
    period_ns = 1_000_000
    for i in range(1000):  # warm-up
        cpu.memory.x[i % 8] = (i // 7) & 1
        cpu.scan(i * period_ns, period_ns)
    best = float("inf")
    for rep in range(5):
        t0 = time.perf_counter()
        base = (1000 + rep * scans) * period_ns
        for i in range(scans):
            cpu.scan(base + i * period_ns, period_ns)
        best = min(best, (time.perf_counter() - t0) / scans)
    print(f"{n_inst} instructions: {best * 1e6:.2f} µs/scan (best of 5 × {scans} scans)")


if __name__ == "__main__":
    main()
