"""`palletizer fault ...`: inject a fault into a running cell over MQTT, and wait for its answer.

    palletizer fault [--broker HOST:PORT] [--cell NAME] [--timeout S] drive x block [--off]
    palletizer fault drive x alarm [--code AL.10]
    palletizer fault switch x_dog stuck on|off|free
    palletizer fault encoder x error [--off]
    palletizer fault power off|on
    palletizer fault estop press|release
    palletizer fault pulse x lost 100

Publishes the command of docs/services.md ("Fault injection") and prints the service's answer.
Exit 0: applied; 1: refused (faults off, bad value; the reason on one line); 2: no broker, or
no answer in time (is the service running with --mqtt?).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import secrets
import sys
from typing import Any

import aiomqtt

from palletizer.args import positive_seconds, whole_number
from palletizer.mqtt_args import DEFAULT_CELL, broker, cell_name
from protocols import faults
from protocols.mqtt import TOPIC_ROOT


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--broker", type=broker, default=("127.0.0.1", 1883), metavar="HOST:PORT",
                   help="MQTT broker (default 127.0.0.1:1883)")  # fmt: skip
    p.add_argument("--cell", type=cell_name, default=DEFAULT_CELL,
                   help=f"topic subtree palletizer/CELL/ (default {DEFAULT_CELL})")  # fmt: skip
    p.add_argument("--timeout", type=positive_seconds("--timeout"), default=5.0,
                   help="seconds to wait for the answer (default 5)")  # fmt: skip
    what = p.add_subparsers(dest="device", required=True, metavar="DEVICE")
    drive = what.add_parser("drive", help="a drive: block its shaft, or trip an alarm")
    drive.add_argument("axis", choices=faults.AXES)
    act = drive.add_subparsers(dest="action", required=True, metavar="ACTION")
    block = act.add_parser("block", help="lock the shaft (AL.52 once the droop grows)")
    block.add_argument("--off", action="store_true", help="free the shaft again")
    alarm = act.add_parser("alarm", help="the drive trips with an alarm (RES clears it)")
    alarm.add_argument("--code", default="AL.10", help="alarm code, e.g. AL.10 (default)")
    switch = what.add_parser("switch", help="hold a switch at a level")
    switch.add_argument("switch", choices=faults.SWITCHES, metavar="SWITCH",
                        help="x_dog, x_limit_min, x_limit_max, ... w_limit_max")  # fmt: skip
    switch.add_argument("stuck", choices=("stuck",))
    switch.add_argument("level", choices=("on", "off", "free"),
                        help="on = actuated, off = released, free = works again")  # fmt: skip
    enc = what.add_parser("encoder", help="the encoder stops answering (AL.20)")
    enc.add_argument("axis", choices=faults.AXES)
    enc.add_argument("error", choices=("error",))
    enc.add_argument("--off", action="store_true", help="the encoder answers again")
    power = what.add_parser("power", help="cut or restore the cabinet's power")
    power.add_argument("state", choices=("off", "on"))
    estop = what.add_parser("estop", help="press or release the emergency stop")
    estop.add_argument("state", choices=("press", "release"))
    pulse = what.add_parser("pulse", help="pulses lost on an axis's pulse line")
    pulse.add_argument("axis", choices=faults.AXES)
    pulse.add_argument("lost", choices=("lost",))
    pulse.add_argument("pulses", type=whole_number("pulses", low=1), help="how many")


def command_of(args: argparse.Namespace) -> tuple[str, dict[str, Any]]:
    """The topic path under fault/ and the JSON payload the arguments ask for."""
    d = args.device
    if d == "drive" and args.action == "block":
        return f"drive/{args.axis}/block", {"on": not args.off}
    if d == "drive":
        return f"drive/{args.axis}/alarm", {"code": args.code}
    if d == "switch":
        level = {"on": True, "off": False, "free": None}[args.level]
        return f"switch/{args.switch}/stuck", {"level": level}
    if d == "encoder":
        return f"encoder/{args.axis}/error", {"on": not args.off}
    if d == "power":
        return "power", {"on": args.state == "on"}
    if d == "estop":
        return "estop", {"pressed": args.state == "press"}
    return f"pulse/{args.axis}/lost", {"pulses": args.pulses}


async def send(
    host: str, port: int, prefix: str, path: str, body: dict[str, Any], timeout_s: float
) -> dict[str, Any] | None:
    """Publish one command and return the answer with its id (None: none in time)."""
    body = {**body, "id": secrets.token_hex(6)}
    async with aiomqtt.Client(host, port, timeout=timeout_s) as client:
        await client.subscribe(faults.reply_topic(prefix, path), qos=1)
        await client.publish(f"{prefix}/fault/{path}", json.dumps(body).encode(), qos=1)
        try:
            async with asyncio.timeout(timeout_s):
                async for message in client.messages:
                    raw = message.payload if isinstance(message.payload, bytes) else b""
                    try:
                        answer = json.loads(raw)
                    except ValueError:
                        continue
                    if isinstance(answer, dict) and answer.get("id") == body["id"]:
                        return answer
        except TimeoutError:
            return None
    return None


def run_fault(args: argparse.Namespace) -> int:
    host, port = args.broker
    prefix = f"{TOPIC_ROOT}/{args.cell}"
    path, body = command_of(args)
    try:
        answer = asyncio.run(send(host, port, prefix, path, body, args.timeout))
    except aiomqtt.MqttError as exc:
        print(f"palletizer fault: error: broker {host}:{port}: {exc}", file=sys.stderr)
        return 2
    if answer is None:
        print(f"palletizer fault: error: no answer on {faults.reply_topic(prefix, path)} "
              f"within {args.timeout:g} s (is the cell running with --mqtt?)",
              file=sys.stderr)  # fmt: skip
        return 2
    if not answer.get("ok"):
        print(f"palletizer fault: {answer.get('error')}", file=sys.stderr)
        return 1
    print(f"fault/{path}: {answer.get('done')}")
    return 0
