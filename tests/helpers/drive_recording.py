"""A frozen recording of the MR-J4-A model: input sequences and the state after every step.

    python -m tests.helpers.drive_recording     # rewrites tests/emulator/drive/data/...

tests/emulator/drive/test_recording.py replays the recorded inputs on the model as it is now
and compares every step's observation exactly (floats too: JSON keeps a float's repr, which
round-trips). The file was written once, from the drive model before `advance` was reduced to
calls of decode_lines/follow/z_window_hit (it then had its own inlined copy of them), so a
change of behaviour shows up as a difference from that recording, not from a third copy of the
rules. Regenerate it only for a deliberate behaviour change, and say so in the commit.

The scenarios cover every PA13 form and logic (and a filter digit that binds), stroke ends in
both shaft senses, AL.35 and AL.52 with reset, EM2, servo off coasting, power off/on, blocked
shafts, gear and parameter changes, uneven intervals, and restore() into a fresh drive.

Regenerated (deliberate behaviour changes, issue 12): PC24 renamed PC43 and PA05 = 0 replaced
by PA21 = 0001h (every row unchanged); then RD RD_DELAY_NS after SON with the pulses before it
lost: a WAIT_RD interval after each servo-on a scenario moves from, and the lost count as a
thirteenth column. Against the earlier recording every row is unchanged (the waits and the SON
rows before them left aside, the new column too) except after a reset with SON held in
"filter 500k", "AL.35 lines" and "alarms", where RD now comes 100 ms later and the pulses of
that wait are lost.
"""

from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Any

from cellspec.errors import PalletizerError
from emulator.drive.mrj4a import MRJ4A, RD_DELAY_NS, DriveParams
from emulator.signals import LineSignal

PATH = Path(__file__).resolve().parents[1] / "emulator" / "drive" / "data" / "drive_recording.json"
N = 4_194_304  # encoder pulses per revolution
MS = 1_000_000

Op = list[Any]
Row = list[Any]


def observe(d: MRJ4A) -> Row:
    """What a step leaves: the core's numbers, the outputs and flags (one int), the alarm and
    warning codes and the monitor's command frequency."""
    c = d.snapshot()["core"]
    op, inp, alm, rd = d.outputs()
    bits = (c["pp_level"], c["np_level"], c["over_frequency"], c["op"], c["blocked"])
    flags = 0
    for k, bit in enumerate((*bits, op, inp, alm, rd, d.zsp)):
        flags |= int(bool(bit)) << k
    return [
        c["position_f"],
        c["speed_enc_s"],
        c["cmd_base_enc"],
        c["cmd_num"],
        c["cum_command_pls"],
        c["feedback_origin_enc"],
        c["last_net_pls"],
        c["state"],
        c["alarm"],
        d.warning,
        flags,
        d.monitor().command_pulse_frequency_kpps,
        c["lost_command_pls"],
    ]


def apply(d: MRJ4A, op: Op, saved: list[dict[str, Any]]) -> MRJ4A:
    """Run one recorded op on `d`; returns the drive to go on with (a fresh one after "load")."""
    kind = op[0]
    if kind == "a":  # advance: dt_ns, PP pulses, PP level, NP pulses, NP level
        _, dt_ns, pp_n, pp_l, np_n, np_l = op
        d.advance(dt_ns, LineSignal(pp_n, bool(pp_l)), LineSignal(np_n, bool(np_l)))
    elif kind == "i":  # input terminals, bits: SON LSP LSN EM2 RES CR
        b = [bool(op[1] >> k & 1) for k in range(6)]
        d.set_inputs(son=b[0], lsp=b[1], lsn=b[2], em2=b[3], res=b[4], cr=b[5])
    elif kind == "off":
        d.power_off()
    elif kind == "on":
        d.power_on()
    elif kind == "reset":
        d.reset()
    elif kind == "block":
        d.set_blocked(bool(op[1]))
    elif kind == "place":
        d.place_shaft(op[1])
    elif kind == "param":
        d.set_parameter(op[1], op[2])
    elif kind == "save":
        saved.append(d.snapshot())
    elif kind == "load":  # restore the last save into a fresh drive (no caches)
        fresh = MRJ4A()
        fresh.restore(json.loads(json.dumps(saved[-1])))
        return fresh
    else:
        raise ValueError(f"drive recording: unknown op {op!r}")
    return d


def replay(params: dict[str, Any], ops: list[Op]) -> list[Row]:
    """The observation after every op (["error", class name] where the op raised)."""
    d = MRJ4A(DriveParams(**params), name="r")
    saved: list[dict[str, Any]] = []
    rows: list[Row] = []
    for op in ops:
        try:
            d = apply(d, op, saved)
        except PalletizerError as err:
            rows.append(["error", type(err).__name__])
            continue
        rows.append(observe(d))
    return rows


# ---- the scenarios (generated once, seeded) ----------------------------------------------
ON, ALL_CLOSED = 0b1111, 0b1111  # SON, LSP, LSN, EM2 (RES, CR open)
# RD comes RD_DELAY_NS after SON (docs/drive.md): one idle interval of that length after a
# servo-on the scenario means to move from (lines at rest OFF, as a new drive's).
WAIT_RD: Op = ["a", RD_DELAY_NS, 0, 0, 0, 0]


def _lines(rng: random.Random, form: int, top: int, direction: bool) -> Op:
    """One advance op for a PA13 form: pulses up to `top` per interval, mostly `direction`."""
    dt = MS if rng.random() < 0.8 else rng.choice([500_000, 3 * MS, 1_234_567, 250_000])
    top = top * dt // MS  # the same frequency whatever the interval
    n = rng.randint(0, top) if rng.random() < 0.85 else 0
    if form == 1:  # pulse + sign; now and then the sign line pulses too (a wiring mistake)
        np_n = rng.randint(0, top) if rng.random() < 0.05 else 0
        return ["a", dt, n, int(rng.random() < 0.03), np_n, int(direction)]
    if form == 0:  # trains: one line at a time, stray rest levels now and then
        pp_n, np_n = (n, 0) if direction else (0, n)
        if rng.random() < 0.08:
            np_n, pp_n = pp_n, rng.randint(0, top // 4)
        return ["a", dt, pp_n, int(rng.random() < 0.05), np_n, int(rng.random() < 0.05)]
    # A/B: pairs, single channels (dither) and rest-level steps
    return [
        "a",
        dt,
        n if rng.random() < 0.7 else 0,
        int(rng.random() < 0.5),
        n if rng.random() < 0.7 else rng.randint(0, top),
        int(rng.random() < 0.5),
    ]


def _moves(rng: random.Random, form: int, count: int, top: int) -> list[Op]:
    """Runs of pulses in one direction, then quiet spells (settling, reversals)."""
    ops: list[Op] = []
    direction = True
    while len(ops) < count:
        if rng.random() < 0.3:
            direction = not direction
        ops += [_lines(rng, form, top, direction) for _ in range(rng.randint(2, 12))]
        ops += [["a", MS, 0, 0, 0, int(direction)]] * rng.randint(0, 8)
    return ops[:count]


def _events(rng: random.Random, form: int, top: int, count: int, events: list[Op]) -> list[Op]:
    """Moves with `events` dropped in at random places."""
    ops = _moves(rng, form, count, top)
    for ev in events:
        ops.insert(rng.randint(1, len(ops)), ev)
    return ops


def scenarios() -> list[dict[str, Any]]:
    rng = random.Random(20261215)
    sign = {"pa13": 0x0001, "pa05": 10000}
    out: list[dict[str, Any]] = []

    def add(name: str, params: dict[str, Any], ops: list[Op]) -> None:
        out.append({"name": name, "params": params, "ops": ops})

    # every PA13 form and logic, near a Z-phase (OP), both shaft senses
    forms = ((0x0001, 1), (0x0011, 1), (0x0000, 0), (0x0010, 0), (0x0002, 2), (0x0012, 2))
    for pa13, form in forms:
        for pa14 in (0, 1):
            start = [["place", 3 * N - 2000], ["i", ON], WAIT_RD]
            add(
                f"pa13={pa13:04x} pa14={pa14}",
                {"pa13": pa13, "pa05": 10000, "pa14": pa14},
                start + _moves(rng, form, 35, 60),
            )
    # OP at the window's edges: 1 encoder pulse per command pulse, around a Z-phase
    add(
        "z-phase edges",
        {"pa13": 0x0001, "pa21": 0x0001, "pa06": 1, "pa07": 1, "kp_rad_s": 2000.0},
        [["place", -2 * N - 3], ["i", ON], WAIT_RD, *_moves(rng, 1, 60, 3)],
    )
    # the filter digit binds (500 kpps with a 4 Mpps input): AL.35 above 500 pulses per ms
    add(
        "filter 500k",
        {"pa13": 0x0201, "pa05": 10000, "max_input_pps": 4_000_000},
        [["i", ON], WAIT_RD, *_events(rng, 1, 560, 60, [["i", ON | 0b10000], ["reset"]] * 3)],
    )
    # the loop saturates (300 r/min) and reverses; fractional gear
    add(
        "saturation",
        {
            "pa13": 0x0001,
            "pa21": 0x0001,
            "pa06": 4000,
            "pa07": 7,
            "max_speed_rpm": 300.0,
            "pc43": 20,
        },
        [["place", -5 * N + 100], ["i", ON], WAIT_RD]
        + [["a", MS, 150, 0, 0, 1]] * 30  # 85,714 enc per ms against 20,972: saturated
        + [["a", MS, 150, 0, 0, 0]] * 30  # reversed while saturated
        + [["a", MS, 0, 0, 0, 0]] * 10
        + _moves(rng, 1, 40, 200),
    )
    # AL.35 counts the lines the form counts: PP only for pulse + sign, both for the others
    flood: list[Op] = [["a", MS, 10, 0, 900, 1], ["a", MS, 10, 0, 900, 0], ["reset"]]
    flood += [["i", ON | 0b10000]]
    flood += [["i", ON], WAIT_RD, ["a", MS, 900, 0, 10, 0], ["reset"], ["a", MS, 0, 0, 0, 0]]
    flood += [["reset"]]
    for pa13 in (0x0001, 0x0000, 0x0002):
        add(
            f"AL.35 lines pa13={pa13:04x}",
            {"pa13": pa13, "pa05": 10000},
            [["i", ON], WAIT_RD, *flood],
        )
    # stroke ends: LSP / LSN open and closed while moving (sign and trains, both senses)
    for pa13, form, pa14 in ((0x0001, 1, 0), (0x0001, 1, 1), (0x0000, 0, 0), (0x0002, 2, 1)):
        ends: list[Op] = [["i", 0b1101], ["i", ON], ["i", 0b1011], ["i", ON]]
        ends += [["i", 0b1001], ["i", ON]]
        add(
            f"stroke ends pa13={pa13:04x} pa14={pa14}",
            {"pa13": pa13, "pa05": 10000, "pa14": pa14},
            [["i", ON], WAIT_RD, *_events(rng, form, 150, 55, ends)],
        )
    # alarms: AL.35 (and a reset refused while still too fast), AL.52 (saturated and blocked)
    alarm_events: list[Op] = [
        ["a", MS, 250, 0, 0, 1],
        ["reset"],
        ["i", ON | 0b10000],
        ["i", ON],
        ["block", 1],
        ["block", 0],
        ["reset"],
        ["i", ON | 0b100000],
        ["i", ON],
    ]
    add(
        "alarms",
        {**sign, "pc43": 1, "max_speed_rpm": 100.0},
        [["i", ON], WAIT_RD]
        + [["a", MS, 250, 0, 0, 1], ["a", MS, 250, 0, 0, 1], ["reset"], ["a", MS, 0, 0, 0, 1]]
        + [["reset"], ["i", ON], WAIT_RD]
        + [["a", MS, 200, 0, 0, 1]] * 60  # 100 r/min: the droop passes 1 rev, AL.52
        + [["i", ON | 0b10000], ["i", ON]]
        + _events(rng, 1, 200, 60, alarm_events),
    )
    # power, EM2, servo off coasting (PC51 = 0: at once), parameters while servo off
    power_events: list[Op] = [
        ["off"],
        ["on"],
        ["i", 0b0111],
        ["i", ON],
        ["i", 0b1110],
        ["param", "PC51", 0],
        ["param", "PA10", 3],
        ["i", ON],
        ["off"],
        ["a", MS, 10, 0, 0, 1],
        ["on"],
        ["on"],
        ["param", "PA05", 2000],
    ]
    add(
        "power", {**sign, "pc51": 40}, [["i", ON], WAIT_RD, *_events(rng, 1, 120, 90, power_events)]
    )
    # restore mid-move into a fresh drive, twice, and blocked while servo off
    pause: list[Op] = [["i", 0b1110], ["save"], ["a", MS, 0, 0, 0, 1], ["load"], ["block", 1]]
    add(
        "restore",
        dict(sign),
        [
            ["i", ON],
            WAIT_RD,
            *_moves(rng, 1, 25, 150),
            ["save"],
            ["load"],
            *_moves(rng, 1, 25, 150),
            *pause,
            ["i", ON],
            WAIT_RD,
            *_moves(rng, 1, 20, 150),
            ["block", 0],
            ["save"],
            ["load"],
            *_moves(rng, 1, 20, 150),
        ],
    )
    return out


def record() -> dict[str, Any]:
    runs = scenarios()
    for run in runs:
        run["rows"] = replay(run["params"], run["ops"])
    return {"about": __doc__.splitlines()[0], "scenarios": runs}


def main() -> None:
    PATH.parent.mkdir(parents=True, exist_ok=True)
    data = record()
    with PATH.open("w") as f:
        f.write('{"about": ' + json.dumps(data["about"]) + ', "scenarios": [\n')
        for k, run in enumerate(data["scenarios"]):
            f.write(json.dumps(run, separators=(",", ":")))
            f.write(",\n" if k + 1 < len(data["scenarios"]) else "\n")
        f.write("]}\n")
    steps = sum(len(r["ops"]) for r in data["scenarios"])
    print(f"{PATH}: {len(data['scenarios'])} scenarios, {steps} steps")


if __name__ == "__main__":
    main()
