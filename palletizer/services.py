"""`palletizer plc`, `palletizer drive`, `palletizer mechanics`, `palletizer health`: the cell as
one asyncio service per device, wired by the field link (docs/services.md).

    palletizer plc [--port 5020] [--link 127.0.0.1:5021] [--speed F|max] [--field DEVICES]
                   [--allow-from CIDR[,CIDR]] [--read-only] [--writable contract|all]
    palletizer drive --axis x|y|z|w [--link HOST:PORT|PATH]
    palletizer mechanics [--link HOST:PORT|PATH]
    palletizer health --port N          # exit 0 when the service's probe says "ok"

Every service: --config, --log-level, --health-port (a probe a compose healthcheck asks);
SIGTERM or Ctrl-C stops it cleanly (sockets closed, exit 0).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import signal
import sys
from collections.abc import Awaitable, Callable
from pathlib import Path

from cellspec.description import CellDescription
from cellspec.loader import load_cell, read_text_file
from palletizer.args import positive_seconds, speed_factor, whole_number
from palletizer.mqtt_args import add_mqtt_arguments, print_mqtt_summary
from palletizer.serve import access_policy, add_modbus_face_arguments, warn_if_open
from palletizer.service_mqtt import HostedStation, plc_edge, station_edge
from protocols.fieldlink import AXES, DEVICES, MECHANICS
from protocols.fieldlink_runtime import LinkedPlc
from protocols.fieldlink_station import FieldStation
from protocols.modbus_server import ModbusServer
from protocols.pacing import precise_event_loop

DEFAULT_LINK = "127.0.0.1:5021"
LOG_LEVELS = ("debug", "info", "warning", "error")
log = logging.getLogger("palletizer.services")


def devices_list(text: str) -> tuple[str, ...]:
    """--field / --wait-for: 'all', 'none', or a comma list of x, y, z, w, mechanics."""
    t = text.strip().lower()
    if t == "all":
        return DEVICES
    if t == "none":
        return ()
    names = tuple(n.strip() for n in t.split(","))
    bad = [n for n in names if n not in DEVICES]
    if bad:
        raise argparse.ArgumentTypeError(
            f"{text!r}: unknown device {bad[0]!r} (known: {', '.join(DEVICES)}, all, none)"
        )
    return names


def link_address(text: str) -> str:
    """--link: HOST:PORT, or a Unix socket path (contains a '/')."""
    if "/" in text:
        return text
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(
            f"--link {text!r}: expected HOST:PORT (port 0-65535) or a socket path"
        )
    return f"{host or '127.0.0.1'}:{port}"


def _common(p: argparse.ArgumentParser, *, connects: bool) -> None:
    p.add_argument("--config", type=Path, default=None, help="cell description TOML")
    p.add_argument(
        "--link",
        type=link_address,
        default=DEFAULT_LINK,
        metavar="HOST:PORT|PATH",
        help=f"field link address to {'connect to' if connects else 'listen on'} "
        f"(default {DEFAULT_LINK}; a path = Unix socket)",
    )
    p.add_argument("--log-level", choices=LOG_LEVELS, default="info", help="default info")
    p.add_argument(
        "--health-port",
        type=whole_number("--health-port", low=0, high=65535),
        default=None,
        metavar="PORT",
        help="serve a health probe on 127.0.0.1:PORT (see `palletizer health`)",
    )


def add_plc_arguments(p: argparse.ArgumentParser) -> None:
    _common(p, connects=False)
    add_modbus_face_arguments(p)
    p.add_argument(
        "--speed",
        type=speed_factor,
        default=1.0,
        metavar="FACTOR|max",
        help="virtual time per wall time (default 1); 'max' = lockstep, free",
    )
    p.add_argument(
        "--field",
        type=devices_list,
        default=(),
        metavar="DEVICES",
        help="field devices to run inside this process: all, or e.g. x,y,mechanics",
    )
    p.add_argument(
        "--wait-for",
        type=devices_list,
        default=DEVICES,
        metavar="DEVICES",
        help="devices that must join before the clock starts (default all)",
    )
    p.add_argument(
        "--dead-after-ms",
        type=whole_number("--dead-after-ms", low=1),
        default=None,
        help="a station silent this long is a dead device (default 1000 paced, 10000 at max)",
    )
    add_mqtt_arguments(p)


def add_drive_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--axis", choices=AXES, required=True, help="which MR-J4-A: x, y, z or w")
    _station_arguments(p)


def add_mechanics_arguments(p: argparse.ArgumentParser) -> None:
    _station_arguments(p)
    p.add_argument(
        "--drives",
        type=drive_list,
        default=(),
        metavar="AXES",
        help="also carry these drives in this process, e.g. x,y,z,w (one station; "
        "with all four, one round trip per interval)",
    )


def _station_arguments(p: argparse.ArgumentParser) -> None:
    _common(p, connects=True)
    p.add_argument(
        "--connect-timeout-s",
        type=positive_seconds("--connect-timeout-s"),
        default=10.0,
        help="keep trying to reach the plc this long (default 10; "
        "only before joining: a joined station never reconnects)",
    )
    add_mqtt_arguments(p)


def drive_list(text: str) -> tuple[str, ...]:
    """--drives: a comma list of x, y, z, w."""
    names = tuple(n.strip().lower() for n in text.split(","))
    bad = [n for n in names if n not in AXES]
    if bad or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(
            f"--drives {text!r}: expected distinct axes from x, y, z, w, comma-separated"
        )
    return names


def add_health_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="probe address (default 127.0.0.1)")
    p.add_argument(
        "--port",
        type=whole_number("--port", low=1, high=65535),
        required=True,
        help="the service's --health-port",
    )
    p.add_argument("--timeout-s", type=float, default=2.0, help="default 2")


def _setup_logging(level: str) -> None:
    logging.basicConfig(
        level=level.upper(),
        stream=sys.stderr,
        format='ts=%(asctime)s level=%(levelname)s logger=%(name)s msg="%(message)s"',
    )


async def _health_server(port: int, status: Callable[[], str]) -> asyncio.Server:
    async def answer(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        writer.write((status() + "\n").encode())
        with contextlib.suppress(ConnectionError):
            await writer.drain()
        writer.close()

    return await asyncio.start_server(answer, "127.0.0.1", port, reuse_address=True)


async def _until_signal(
    role: str, work: Awaitable[None], status: Callable[[], str], health_port: int | None
) -> None:
    """Run `work` until it ends or SIGINT/SIGTERM; its errors propagate."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    health = await _health_server(health_port, status) if health_port is not None else None
    task = asyncio.ensure_future(work)
    waiter = asyncio.create_task(stop.wait(), name="stop-signal")
    try:
        await asyncio.wait({task, waiter}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in (task, waiter):
            t.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        if health is not None:
            health.close()
            await health.wait_closed()
    if task.done() and not task.cancelled() and task.exception() is not None:
        raise task.exception()  # type: ignore[misc]
    if stop.is_set():
        log.info("%s: stopped by signal", role)


def _run(role: str, main: Callable[[], Awaitable[None]]) -> int:
    try:
        with asyncio.Runner(loop_factory=precise_event_loop) as runner:
            runner.run(main())  # type: ignore[arg-type]
    except OSError as exc:
        print(f"palletizer {role}: error: {exc}", file=sys.stderr)
        return 2
    return 0


def run_plc(args: argparse.Namespace) -> int:
    _setup_logging(args.log_level)
    desc = load_cell(args.config)
    text, file = _program(args.program)
    host, port, path = _split(args.link)
    dead_ms = args.dead_after_ms or (10_000 if args.speed is None else 1000)
    linked = LinkedPlc(
        desc,
        program=text,
        program_file=file,
        host=host,
        port=port,
        path=path,
        reply_timeout_s=dead_ms / 1000,
    )
    warn_if_open("plc", args)
    state = {"phase": "starting"}
    station = _station(desc, tuple(args.field), args) if args.field else None
    edge = plc_edge(args, linked, station if isinstance(station, HostedStation) else None)

    async def main() -> None:
        async with (
            linked.master,
            ModbusServer(
                linked,
                host=args.host,
                port=args.port,
                station=args.station,
                access=access_policy(args),
            ) as modbus,
        ):
            speed = "max (lockstep)" if args.speed is None else f"{args.speed:g}x"
            print(
                f"palletizer plc: Modbus TCP on {modbus.address[0]}:{modbus.address[1]}, "
                f"field link on {linked.master.address}, speed {speed}",
                flush=True,
            )
            async with asyncio.TaskGroup() as tg:
                if edge is not None:
                    tg.create_task(edge.run(), name="mqtt")
                if station is not None:
                    tg.create_task(station.run(linked.master.address), name="field-in-process")
                await linked.master.wait_for(set(args.wait_for))
                state["phase"] = "running"
                log.info("plc: %s joined, clock starts", ", ".join(args.wait_for) or "none")
                tg.create_task(linked.run(args.speed), name="plc-clock")

    def status() -> str:
        alive = sorted(d for d, up in linked.master.image.alive.items() if up)
        word = "ok" if state["phase"] == "running" else "starting"
        return f"{word} plc now_ns={linked.now_ns} field={','.join(alive) or 'none'}"

    code = _run("plc", lambda: _until_signal("plc", main(), status, args.health_port))
    print_mqtt_summary("plc", edge)
    if code == 0:
        print(
            f"palletizer plc: stopped after {linked.now_ns / 1e9:.3f} s of virtual time, "
            f"{linked.scans} scans",
            flush=True,
        )
    return code


def _station(
    desc: CellDescription, devices: tuple[str, ...], args: argparse.Namespace
) -> FieldStation:
    """The field devices of a process: hosted (telemetry, line faults) when MQTT is on."""
    return FieldStation(desc, devices) if args.mqtt is None else HostedStation(desc, devices)


def _station_main(
    role: str, service: str, devices: tuple[str, ...], args: argparse.Namespace
) -> int:
    _setup_logging(args.log_level)
    station = _station(load_cell(args.config), devices, args)
    edge = station_edge(args, station, service) if isinstance(station, HostedStation) else None
    lost: list[str] = []

    async def work() -> None:
        mqtt = None if edge is None else asyncio.create_task(edge.run(), name="mqtt")
        try:
            await station.run(args.link, retry_s=args.connect_timeout_s)
            lost.append(args.link)
        finally:
            if mqtt is not None:  # marks the service offline
                mqtt.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await mqtt

    def status() -> str:
        return f"{'ok' if station.joined else 'starting'} {role} intervals={station.intervals}"

    code = _run(role, lambda: _until_signal(role, work(), status, args.health_port))
    print_mqtt_summary(role, edge)
    if code == 0 and lost:
        print(
            f"palletizer {role}: error: the plc at {args.link} closed the field link",
            file=sys.stderr,
        )
        return 1
    return code


def run_drive(args: argparse.Namespace) -> int:
    return _station_main("drive", f"drive-{args.axis}", (args.axis,), args)


def run_mechanics(args: argparse.Namespace) -> int:
    return _station_main("mechanics", "mechanics", (*args.drives, MECHANICS), args)


def run_health(args: argparse.Namespace) -> int:
    async def ask() -> str:
        reader, writer = await asyncio.open_connection(args.host, args.port)
        line = await reader.readline()
        writer.close()
        return line.decode().strip()

    try:
        line = asyncio.run(asyncio.wait_for(ask(), args.timeout_s))
    except (OSError, TimeoutError) as exc:
        print(f"palletizer health: {args.host}:{args.port}: no probe answer ({exc})")
        return 1
    print(line)
    return 0 if line.startswith("ok ") else 1


def _program(program: Path | None) -> tuple[str | None, str]:
    if program is None:
        return None, "palletizer.il"
    return read_text_file(program, what="program"), str(program)  # bounded, as the emulator's


def _split(address: str) -> tuple[str, int, str | None]:
    if "/" in address:
        return "127.0.0.1", 0, address
    host, _, port = address.rpartition(":")
    return host, int(port), None
