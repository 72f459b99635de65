"""`palletizer hmi OPERATION`: the operator's commands against a PLC over Modbus TCP.

    palletizer hmi home [--host H] [--port P] [--unit N] [--timeout S]
    palletizer hmi teach                  # read the current pulse coordinates (as TOML)
    palletizer hmi move X Y Z [W]         # linked absolute move (w follows y if omitted)
    palletizer hmi grip | release
    palletizer hmi run [--boxes N] [--config FILE] [--resume] [--home] [--pace F] [--json]
    palletizer hmi status [--config FILE]
    palletizer hmi reset

Every operation that commands the PLC (home, move, grip, release, run, reset) holds the PLC's
controller lease while it runs (docs/register-map.md): one that finds another controller's
lease prints one line naming the owner and exits 1 without commanding anything; `--take-over`
takes the lease anyway. `teach` and `status` only read.

The connection options may stand before or after the operation. Each command prints what it
did; an alarm, a lost connection or a time-out prints one clear line and exits 1 (the PLC is
left as it is; nothing is retried). Ctrl-C, SIGTERM or SIGHUP during `home`, `move` or `run`
sends the PLC's stop command, waits (bounded) until the axes stand, prints one line and exits
128 + the signal (130 for Ctrl-C; SIGHUP counts as SIGTERM, 143).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import sys
import time
from collections.abc import Awaitable, Callable

from cellspec.loader import load_cell
from hmi.client import HOME_TIMEOUT_S, HmiError, NoAnswerError, PlcClient
from hmi.job import ProgressBar, move_linked, run_job
from hmi.kinematics import Kinematics, round_pls
from hmi.links import ModbusLink
from hmi.plan import plan_job
from hmi.resume import locate
from palletizer.args import add_config_options, boxes, positive_seconds, unit_id, whole_number
from protocols import contract
from protocols.modbus_server import DEFAULT_STATION, ModbusServer
from protocols.pacing import CountingCore

STOP_TIMEOUT_S = 10.0  # after a signal: how long the axes may take to stand (ours)
_MOTION = ("home", "move", "run")  # the operations a signal stops with cmd_stop
_READ_ONLY = ("teach", "status")  # the operations that need no lease


def _connection_options(p: argparse.ArgumentParser, *, after: bool) -> None:
    """--host --port --unit --timeout. Declared on `hmi` and again on each operation with
    SUPPRESS defaults, so a value given after the operation wins and none given leaves the
    one before it (or the default) alone."""

    def default(value: object) -> object:
        return argparse.SUPPRESS if after else value

    p.add_argument("--host", default=default("127.0.0.1"), help="PLC address (default 127.0.0.1)")
    p.add_argument("--port", type=whole_number("--port", low=1, high=65535), default=default(5020),
                   help="Modbus TCP port (default 5020)")  # fmt: skip
    p.add_argument("--unit", type=unit_id, default=default(1),
                   help="Modbus unit id 0-255 (default 1; `palletizer emulator` answers "
                   "0, 255 and its own --unit)")  # fmt: skip
    p.add_argument("--timeout", type=positive_seconds("--timeout"), default=default(3.0),
                   help="per-request time-out, s (default 3)")  # fmt: skip
    p.add_argument("--take-over", action="store_true", default=default(False),
                   help="take the PLC's controller lease even if another HMI holds it")  # fmt: skip


_DESCRIPTIONS = {
    "home": (
        "home all axes (required after power-on, an e-stop or a drive alarm)",
        "Command the PLC's homing (cmd_home): x runs to its rear limit, then every axis does "
        "its zero return (DSZR / the 1PG's). Waits until st_homed and prints the positions.",
    ),
    "teach": (
        "read the current pulse coordinates of every axis",
        "Print the current values of x, y, z as a [teach.*] table for a cell file "
        "(w follows y and is not taught).",
    ),
    "move": (
        "linked absolute move to pulse coordinates",
        "One linked move of all four axes to X Y Z [W] pulses, frequencies by eqs. 17-18 "
        "(docs/kinematics.md); w defaults to following y. Needs the robot homed.",
    ),
    "grip": ("close the gripper", "Close the gripper (cmd_grip) and wait for its sensor."),
    "release": (
        "open the gripper",
        "Open the gripper (cmd_release); the PLC counts a placed box (D500) if one was held.",
    ),
    "run": (
        "run a pallet job (home first)",
        "Plan the job from the cell description and run it box after box; every arrival is "
        "checked against the plan. --resume continues an interrupted job from the PLC's own "
        "box counter (D500): a held box is carried on to its place first.",
    ),
    "status": (
        "show the PLC's state, alarms, positions and where a job stands",
        "One poll of the PLC: NOT HOMED when the positions are not referenced, the status "
        "flags, the alarm bits, the current values, and the job's progress (D500, the "
        "gripper, the segment the robot stands on) against the job of --config.",
    ),
    "reset": (
        "reset alarms (once their cause is gone)",
        "Command cmd_reset (PLC and drive alarms); fails if an alarm's cause is still present.",
    ),
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    _connection_options(p, after=False)
    ops = p.add_subparsers(dest="operation", required=True, metavar="OPERATION")
    sub: dict[str, argparse.ArgumentParser] = {}
    for name, (short, long) in _DESCRIPTIONS.items():
        sub[name] = ops.add_parser(name, help=short, description=long)
        _connection_options(sub[name], after=True)
    mv = sub["move"]
    for axis in ("x", "y", "z"):
        mv.add_argument(axis, type=int, help=f"{axis} target, pulses")
    mv.add_argument("w", type=int, nargs="?", default=None,
                    help="w target, pulses (default: follow y, w = y × wrist ratio)")  # fmt: skip
    add_config_options(mv, help_text="cell description (for f_max and the wrist ratio), "
                       "layered over the shipped defaults")  # fmt: skip
    run = sub["run"]
    run.add_argument("--boxes", type=boxes, default=None, help="boxes 1..N (default: all)")
    add_config_options(run)
    run.add_argument("--resume", action="store_true",
                     help="continue an interrupted job from the PLC's box counter D500 "
                     "instead of starting over (which zeroes D500)")  # fmt: skip
    run.add_argument("--home", action="store_true", help="home all axes first")
    run.add_argument("--pace", type=_pace, default=1.0, metavar="FACTOR",
                     help="the slowest pace the time-outs allow for, PLC s per wall s "
                     "(default 1: a real FX3U; e.g. 0.1 for an emulator on a loaded "
                     "machine)")  # fmt: skip
    run.add_argument("--json", action="store_true",
                     help="no progress bar; print the summary as one JSON object")  # fmt: skip
    st = sub["status"]
    st.add_argument("--boxes", type=boxes, default=None,
                    help="the job's boxes 1..N, to say where it stands (default: all)")  # fmt: skip
    add_config_options(st)


def _pace(text: str) -> float:
    """--pace: a factor > 0 and ≤ 1000."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--pace {text!r}: not a number") from None
    if not 0 < value <= 1000:  # (also NaN)
        raise argparse.ArgumentTypeError(f"--pace {text!r}: must be > 0 and ≤ 1000")
    return value


async def _home(plc: PlcClient, args: argparse.Namespace) -> None:
    st = await plc.home()
    print(f"homed; positions (pls): {st.positions_pls}")


async def _teach(plc: PlcClient, args: argparse.Namespace) -> None:
    st = await plc.status()
    x, y, z, w = st.positions_pls
    if not st.homed:
        print("# warning: NOT HOMED: these coordinates are unreferenced and mean nothing yet")
    print(f"# taught point (w = {w} follows y)\nx_pls = {x}\ny_pls = {y}\nz_pls = {z}")


async def _move(plc: PlcClient, args: argparse.Namespace) -> None:
    desc = load_cell(args.config)
    kin = Kinematics.from_cell(desc)
    # the plan's own rounding rule (round_pls), so a taught point gets the w the plan gives it
    w = args.w if args.w is not None else int(round_pls(kin.wrist_pls(args.y)))
    target = (args.x, args.y, args.z, w)
    st = await plc.status()
    if not st.homed:
        raise HmiError("not homed: run `palletizer hmi home` first")
    here = await move_linked(
        plc, st.positions_pls, target, f_max_hz=desc.motion.f_max_hz, f_min_hz=desc.motion.f_min_hz
    )
    print(f"arrived at {here}")


async def _grip(plc: PlcClient, args: argparse.Namespace) -> None:
    await plc.grip()
    print("gripper closed")


async def _release(plc: PlcClient, args: argparse.Namespace) -> None:
    await plc.release()
    print("gripper open")


async def _run(plc: PlcClient, args: argparse.Namespace) -> None:
    job = plan_job(load_cell(args.config), boxes=args.boxes)
    scale = max(1.0, 1.0 / args.pace)  # wall s per PLC s, for the time-outs
    t0 = time.monotonic()
    if args.home:
        await plc.home(timeout_s=HOME_TIMEOUT_S * scale)
    homed_s = time.monotonic() - t0
    if args.resume:
        st = await plc.status()
        holding = st.flag("st_gripped")
        if st.homed and locate(job, boxes_placed=st.boxes_placed, holding=holding,
                               positions_pls=st.positions_pls).finished:  # fmt: skip
            print(f"nothing to resume: {st.boxes_placed} of {len(job.boxes)} boxes placed (D500)")
            return
    progress = None if args.json else ProgressBar()
    result = await run_job(plc, job, on_progress=progress, resume=args.resume, time_scale=scale)
    if result.resumed is not None and not args.json:
        print(f"resumed: {result.resumed.describe()}")
    if args.json:  # the keys `palletizer demo --json` shares; the rest is what Modbus shows
        summary = {
            "boxes_planned": result.boxes_planned,
            "boxes_placed": result.boxes_placed_plc,
            "moves": result.moves,
            "homing_wall_s": round(homed_s, 3),
            "job_wall_s": round(result.wall_s, 3),
            "wall_s": round(time.monotonic() - t0, 3),
            "largest_planned_spread_s": result.largest_planned_spread_s,
        }
        print(json.dumps(summary))
        if result.boxes_placed_plc != result.boxes_planned:
            raise HmiError(
                f"job ended with {result.boxes_placed_plc} of {result.boxes_planned} boxes placed"
            )
        return
    print(
        f"job done: {result.boxes_placed_plc} of {result.boxes_planned} boxes placed "
        f"(PLC counter), {result.moves} moves, {result.wall_s:.1f} s"
    )


async def _status(plc: PlcClient, args: argparse.Namespace) -> None:
    st = await plc.status()
    print(st.describe())
    print(f"boxes placed: {st.boxes_placed}")
    if not st.flag("job_active_view"):  # the HMI clears it when a job has placed its last box
        print(f"job: none active; the last job ended with {st.boxes_placed} boxes placed (D500)")
        return
    if st.lease_owner and st.lease_age_s < contract.LEASE_STALE_S:
        print(f"job: running, controlled by {st.lease_owner}")
        return
    if not st.homed:
        print("job: interrupted (not homed: home, then `palletizer hmi run --resume`)")
        return  # unreferenced positions say nothing about the path
    job = plan_job(load_cell(args.config), boxes=args.boxes)
    try:
        where = locate(
            job,
            boxes_placed=st.boxes_placed,
            holding=st.flag("st_gripped"),
            positions_pls=st.positions_pls,
        )
    except HmiError as exc:
        print(f"job: {exc}")
    else:
        print(where.describe(active=True))


async def _reset(plc: PlcClient, args: argparse.Namespace) -> None:
    st = await plc.reset()
    print(f"reset; alarms: {', '.join(contract.describe_alarm(st.alarm_code)) or 'none'}")


_OPERATIONS: dict[str, Callable[[PlcClient, argparse.Namespace], Awaitable[None]]] = {
    "home": _home,
    "teach": _teach,
    "move": _move,
    "grip": _grip,
    "release": _release,
    "run": _run,
    "status": _status,
    "reset": _reset,
}


def _link(args: argparse.Namespace) -> ModbusLink:
    return ModbusLink(host=args.host, port=args.port, unit=args.unit, timeout_s=args.timeout)


def owner_id() -> int:
    """This HMI's id in the controller lease: its process id (folded into 1-65535)."""
    pid = os.getpid()
    return pid if 1 <= pid <= 0xFFFF else pid % 0xFFFF + 1


def _client(args: argparse.Namespace) -> PlcClient:
    if args.operation in _READ_ONLY:
        return PlcClient(_link(args))
    return PlcClient(_link(args), owner_id=owner_id(), take_over=args.take_over)


def emulator_units() -> str:
    """The unit ids a default `palletizer emulator` answers, from its Modbus server itself."""
    units = sorted(ModbusServer(CountingCore(), station=DEFAULT_STATION).accepted_units)
    return ", ".join(str(u) for u in units[:-1]) + f" and {units[-1]}"


async def _stop_after_signal(args: argparse.Namespace, signum: int) -> str:
    """A fresh connection (the interrupted one may hold a request in flight): cmd_stop, then
    wait until the axes stand. Returns what happened, for the one line printed."""
    name = signal.Signals(signum).name
    if args.operation not in _MOTION:
        return f"interrupted ({name})"
    try:
        async with PlcClient(_link(args)) as plc:
            st = await plc.stop(timeout_s=STOP_TIMEOUT_S)  # cmd_stop needs no lease
            # the interrupted operation's lease, released (the PLC ignores it if not ours)
            lease = contract.INDEX["lease_request_id"]
            await plc.write_registers(lease, [owner_id(), contract.LEASE_RELEASE])
    except HmiError as exc:
        return f"interrupted ({name}); stop command sent, but: {exc}"
    tail = ""
    if args.operation == "run":
        tail = f"; {st.boxes_placed} boxes placed (`palletizer hmi run --resume` continues)"
    return f"interrupted ({name}): stop command sent, axes stopped at {st.positions_pls}{tail}"


async def _operate(args: argparse.Namespace) -> int:
    """Run the operation; a SIGINT/SIGTERM/SIGHUP cancels it and stops the axes."""
    task = asyncio.current_task()
    assert task is not None
    loop = asyncio.get_running_loop()
    received: list[int] = []

    def on_signal(signum: int) -> None:
        if not received:  # a second signal while stopping changes nothing (the stop is bounded)
            received.append(signum)
            task.cancel()

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        loop.add_signal_handler(sig, on_signal, sig)
    try:
        async with _client(args) as plc:
            await _OPERATIONS[args.operation](plc, args)
        return 0
    except asyncio.CancelledError:
        if not received:
            raise
        task.uncancel()
        line = await _stop_after_signal(args, received[0])
        if getattr(sys.stderr, "isatty", lambda: False)():
            sys.stderr.write("\n")  # end a progress bar drawn in place
        print(f"palletizer hmi {args.operation}: {line}", file=sys.stderr)
        # SIGHUP counts as SIGTERM (the terminal went away: stop as when told to)
        signum = signal.SIGTERM if received[0] == signal.SIGHUP else received[0]
        return 128 + signum
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            loop.remove_signal_handler(sig)


def run_operation(args: argparse.Namespace) -> int:
    try:
        return asyncio.run(_operate(args))
    except NoAnswerError as exc:
        print(
            f"palletizer hmi {args.operation}: {exc}; is --unit right? a default `palletizer "
            f"emulator` answers units {emulator_units()}",
            file=sys.stderr,
        )
        return 1
    except HmiError as exc:
        print(f"palletizer hmi {args.operation}: {exc}", file=sys.stderr)
        return 1
