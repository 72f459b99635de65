"""Special devices the CPU maintains, and what RUN->STOP and power-on do to device memory.

Everything the CPU writes into the special M/D ranges on its own (outside the program) lives
here or in cpu.py's scan: clocks M8011-M8014, power-on defaults, the STOP clearing rules.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from cellspec.devices import C32_FIRST, C_COUNT, D_GENERAL_END, M_GENERAL_END
from emulator.plc.devices import DeviceMemory
from emulator.plc.positioning.devices import POSITIONING_DEFAULT_WORDS

# Clock relays (FX3U special M): period in ns. Square waves, 50 % duty, phase-locked to
# virtual time 0 and ON during the first half of each period (R: the manual shows the
# periods, not the phase; chosen so the waveform is a pure function of now_ns).
CLOCKS_NS = {8011: 10_000_000, 8012: 100_000_000, 8013: 1_000_000_000, 8014: 60_000_000_000}

M_MEMORY_HOLD_STOP = 8033  # M8033 ON: RUN->STOP keeps the image and data memory (M)
D_WATCHDOG_MS = 8000  # watchdog timer, default 200 ms (M)
WATCHDOG_DEFAULT_MS = 200

RETENTIVE_TIMERS = range(246, 256)  # T246-T255 are battery-backed retentive timers (S)


def init_special_defaults(mem: DeviceMemory) -> None:
    """Write the power-on values of the special D registers the CPU owns, and those of the
    built-in positioning (one table, owned by the positioning module)."""
    d = mem.d
    d[D_WATCHDOG_MS] = WATCHDOG_DEFAULT_MS
    for reg, word in POSITIONING_DEFAULT_WORDS.items():
        d[reg] = word


_CLOCK_TABLE = tuple((dev, period_ns, period_ns // 2) for dev, period_ns in CLOCKS_NS.items())
(_C0, _P0, _H0), (_C1, _P1, _H1), (_C2, _P2, _H2), (_C3, _P3, _H3) = _CLOCK_TABLE


def update_clocks(mem: DeviceMemory, now_ns: int) -> None:
    m = mem.m  # (unrolled: every scan calls this)
    m[_C0] = now_ns % _P0 < _H0
    m[_C1] = now_ns % _P1 < _H1
    m[_C2] = now_ns % _P2 < _H2
    m[_C3] = now_ns % _P3 < _H3


def clear_at_stop(mem: DeviceMemory, timer_frac_ns: list[int]) -> None:
    """RUN -> STOP. Y outputs always go OFF (choice: the physical outputs of a stopped FX3U are
    OFF; the retained Y image of M8033 is not modelled). Unless M8033 is ON, the general
    (non-latched) M, S, T, C and D are cleared too (docs/hardware.md#fx3u-devices: general D
    cleared at RUN->STOP unless M8033, M); latched ranges, special devices and R stay."""
    mem.y[:] = bytes(len(mem.y))
    if mem.m[M_MEMORY_HOLD_STOP]:
        return
    latch = mem.latch
    _clear_general(mem.m, M_GENERAL_END, latch.m)
    _clear_general(mem.s, len(mem.s), latch.s)
    for i in range(D_GENERAL_END):
        if not _in(i, latch.d):
            mem.d[i] = 0
    for i in range(len(mem.ts)):
        if i not in RETENTIVE_TIMERS:
            mem.ts[i] = 0
            mem.tn[i] = 0
            timer_frac_ns[i] = 0
    for i in range(C_COUNT):
        if not _in(i, latch.c):
            mem.cs[i] = 0
            if i < C32_FIRST:
                mem.cn16[i] = 0
            else:
                mem.c32[i - C32_FIRST] = 0


@contextmanager
def keep_retentive_timers(mem: DeviceMemory) -> Iterator[None]:
    """Keep T246-T255 (battery-backed, S) across DeviceMemory.clear_non_latched()."""
    lo, hi = RETENTIVE_TIMERS.start, RETENTIVE_TIMERS.stop
    ts, tn = bytes(mem.ts[lo:hi]), mem.tn[lo:hi]
    yield
    mem.ts[lo:hi] = ts
    mem.tn[lo:hi] = tn


def _in(i: int, ranges: tuple[tuple[int, int], ...]) -> bool:
    return any(a <= i < b for a, b in ranges)


def _clear_general(table: bytearray, end: int, keep: tuple[tuple[int, int], ...]) -> None:
    for i in range(end):
        if table[i] and not _in(i, keep):
            table[i] = 0
