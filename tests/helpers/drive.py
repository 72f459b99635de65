"""Test helpers for the MR-J4-A model: servo on and wait for RD (RD_DELAY_NS after SON,
docs/drive.md "Outputs"), with the lines resting where they are, so the wait counts no pulse."""

from __future__ import annotations

from emulator.drive.mrj4a import MRJ4A, RD_DELAY_NS
from emulator.signals import LineSignal

MS = 1_000_000  # ns


def wait_rd(d: MRJ4A) -> int:
    """Advance idle 1 ms intervals (PP and NP resting at their last levels) until RD is on;
    returns the number of intervals (RD_DELAY_NS / 1 ms from a fresh SON)."""
    core = d.snapshot()["core"]
    pp, np = LineSignal(0, core["pp_level"]), LineSignal(0, core["np_level"])
    for k in range(2 * RD_DELAY_NS // MS + 1):
        if d.rd:
            return k
        d.advance(MS, pp, np)
    raise AssertionError(f"no RD within {2 * RD_DELAY_NS // MS} ms (state {d.state.value})")


def servo_on(d: MRJ4A, **inputs: bool) -> MRJ4A:
    """SON on (with `inputs`, the other terminals) and wait for RD; returns the drive."""
    d.set_inputs(son=True, **inputs)
    wait_rd(d)
    return d
