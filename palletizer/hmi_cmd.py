"""`palletizer hmi ...`: the operator's commands against a PLC over Modbus TCP.

    palletizer hmi [--host H] [--port P] [--unit N] home
    palletizer hmi teach                  # read the current pulse coordinates (as TOML)
    palletizer hmi move X Y Z [W]         # linked absolute move (w follows y if omitted)
    palletizer hmi grip | release
    palletizer hmi run [--boxes N] [--config FILE] [--home] [--json]
    palletizer hmi status
    palletizer hmi reset

Each command prints what it did; an alarm, a lost connection or a time-out prints one clear
line and exits 1 (the PLC is left as it is; nothing is retried).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import time
from collections.abc import Awaitable, Callable
from pathlib import Path

from cellspec.loader import load_cell
from hmi.client import HmiError, PlcClient
from hmi.job import ProgressBar, move_linked, run_job
from hmi.kinematics import Kinematics, round_pls
from hmi.plan import plan_job
from palletizer.args import boxes, positive_seconds, whole_number
from protocols import contract


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="PLC address (default 127.0.0.1)")
    p.add_argument(
        "--port",
        type=whole_number("--port", low=1, high=65535),
        default=5020,
        help="Modbus TCP port (default 5020)",
    )
    p.add_argument("--unit", type=int, default=1, help="Modbus unit id / station (default 1)")
    p.add_argument(
        "--timeout", type=positive_seconds("--timeout"), default=3.0, help="per-request time-out, s"
    )
    ops = p.add_subparsers(dest="operation", required=True, metavar="OPERATION")
    ops.add_parser("home", help="home all axes (required after power-on)")
    ops.add_parser("teach", help="read the current pulse coordinates of every axis")
    mv = ops.add_parser("move", help="linked absolute move to pulse coordinates")
    for axis in ("x", "y", "z"):
        mv.add_argument(axis, type=int, help=f"{axis} target, pulses")
    mv.add_argument("w", type=int, nargs="?", default=None,
                    help="w target, pulses (default: follow y, w = y × wrist ratio)")  # fmt: skip
    mv.add_argument("--config", type=Path, default=None, help="cell description (for f_max)")
    ops.add_parser("grip", help="close the gripper")
    ops.add_parser("release", help="open the gripper")
    run = ops.add_parser("run", help="run a pallet job (home first)")
    run.add_argument("--boxes", type=boxes, default=None, help="boxes 1..N (default: all)")
    run.add_argument("--config", type=Path, default=None, help="cell description TOML")
    run.add_argument("--home", action="store_true", help="home all axes first")
    run.add_argument("--json", action="store_true",
                     help="no progress bar; print the summary as one JSON object")  # fmt: skip
    ops.add_parser("status", help="show the PLC's status, alarms and positions")
    ops.add_parser("reset", help="reset alarms (once their cause is gone)")


async def _home(plc: PlcClient, args: argparse.Namespace) -> None:
    st = await plc.home()
    print(f"homed; positions (pls): {st.positions_pls}")


async def _teach(plc: PlcClient, args: argparse.Namespace) -> None:
    st = await plc.status()
    x, y, z, w = st.positions_pls
    if not st.homed:
        print("# warning: not homed since power-on: these coordinates mean nothing yet")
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
    t0 = time.monotonic()
    if args.home:
        await plc.home()
    homed_s = time.monotonic() - t0
    result = await run_job(plc, job, on_progress=None if args.json else ProgressBar())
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


async def _operate(args: argparse.Namespace) -> None:
    async with PlcClient(
        host=args.host, port=args.port, unit=args.unit, timeout_s=args.timeout
    ) as plc:
        await _OPERATIONS[args.operation](plc, args)


def run_operation(args: argparse.Namespace) -> int:
    try:
        asyncio.run(_operate(args))
    except HmiError as exc:
        print(f"palletizer hmi {args.operation}: {exc}", file=sys.stderr)
        return 1
    return 0
