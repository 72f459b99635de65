"""`palletizer emulator`: the cell, paced against the wall clock, serving Modbus TCP.

    palletizer emulator [--config FILE] [--host H] [--port P] [--speed FACTOR|max]
                        [--program FILE.il] [--unit N] [--allow-from CIDR[,CIDR]]
                        [--read-only] [--writable contract|all] [--idle-timeout S]
                        [--max-connections N] [--state-dir DIR]
                        [--mqtt HOST:PORT [--cell NAME] [--telemetry-hz HZ] [--allow-faults]]

Ctrl-C (SIGINT), SIGTERM or SIGHUP stops it cleanly: the listening socket closes, open
connections are closed, and the process exits 0. Every flag is bounded and every input file is
read up to cellspec.loader.MAX_INPUT_BYTES (1 MiB); a refusal is one line naming the flag or
file, exit status 2.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import ipaddress
import logging
import signal
import sys
from pathlib import Path

from cellspec.loader import load_cell, read_text_file
from emulator.cell import Cell
from palletizer.args import seconds_or_off, speed_factor, whole_number
from palletizer.mqtt_args import add_mqtt_arguments, mqtt_edge, print_mqtt_summary
from protocols.modbus_access import AccessPolicy, WriteScope, parse_networks
from protocols.modbus_server import (
    DEFAULT_HOST,
    DEFAULT_PORT,
    DEFAULT_STATION,
    MAX_CONNECTIONS,
    ServerStats,
    serve,
)
from protocols.pacing import CellRuntime, precise_event_loop
from protocols.state_store import DEFAULT_INTERVAL_MS, StateStore

MAX_CONNECTIONS_LIMIT = 512  # the precise event loop's select() watches at most 1024 sockets
IDLE_TIMEOUT_MAX_S = 86_400.0
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _networks(text: str) -> tuple[ipaddress.IPv4Network | ipaddress.IPv6Network, ...]:
    try:
        return parse_networks(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--allow-from: {exc}") from None


def add_modbus_face_arguments(p: argparse.ArgumentParser) -> None:
    """The PLC program and the Modbus TCP face with its access options (`access_policy`):
    `palletizer emulator` and `palletizer plc` declare them here, once."""
    p.add_argument(
        "--program",
        type=Path,
        default=None,
        metavar="FILE.il",
        help="PLC program to load instead of the shipped palletizer.il (≤ 1 MiB)",
    )
    p.add_argument("--host", default=DEFAULT_HOST, help=f"listen address (default {DEFAULT_HOST})")
    p.add_argument(
        "--port",
        type=whole_number("--port", low=0, high=65535),
        default=DEFAULT_PORT,
        help=f"Modbus TCP port (default {DEFAULT_PORT}; 0 = any free port)",
    )
    p.add_argument(
        "--unit",
        dest="station",
        metavar="UNIT",
        type=whole_number("--unit", low=1, high=247),
        default=DEFAULT_STATION,
        help=f"Modbus unit id (station number) 1-247 to answer besides 0 and 255, "
        f"as `palletizer hmi --unit` (default {DEFAULT_STATION})",
    )
    access = p.add_argument_group("access (default: any client writes any device, as the FX3U)")
    access.add_argument(
        "--allow-from",
        type=_networks,
        default=(),
        metavar="CIDR[,CIDR]",
        help="accept connections only from these networks",
    )
    access.add_argument(
        "--read-only", action="store_true", help="refuse every write function (exception 01)"
    )
    access.add_argument(
        "--writable",
        choices=[s.value for s in WriteScope],
        default="all",
        help="contract: writes only to the register contract's HMI → PLC "
        "devices, others exception 02 (default all)",
    )


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        help="cell description TOML (default: the packaged one; at most 1 MiB)",
    )
    add_modbus_face_arguments(p)
    p.add_argument(
        "--speed",
        type=speed_factor,
        default=1.0,
        metavar="FACTOR|max",
        help="virtual time per wall time, 0.001-100000 (default 1); 'max' runs free",
    )
    p.add_argument(
        "--idle-timeout",
        type=seconds_or_off("--idle-timeout", high=IDLE_TIMEOUT_MAX_S),
        default=None,
        metavar="S",
        help="close a connection silent for S seconds (default 0 = off)",
    )
    p.add_argument(
        "--max-connections",
        type=whole_number("--max-connections", low=1, high=MAX_CONNECTIONS_LIMIT),
        default=MAX_CONNECTIONS,
        help=f"connection cap; at the cap the idlest connection is closed for a "
        f"new client (default {MAX_CONNECTIONS})",
    )
    p.add_argument(
        "--state-dir",
        type=Path,
        default=None,
        metavar="DIR",
        help="keep the PLC's latched devices in DIR/latched.json across restarts "
        "(written atomically; read at start)",
    )
    p.add_argument(
        "--state-interval-ms",
        type=whole_number("--state-interval-ms", low=10, high=60_000),
        default=DEFAULT_INTERVAL_MS,
        metavar="MS",
        help=f"save the latched devices at most every MS ms (default {DEFAULT_INTERVAL_MS}; "
        "and at a clean stop)",
    )
    add_mqtt_arguments(p)


def build_cell(config: Path | None, program: Path | None) -> Cell:
    """The cell from a description and (optionally) a user program; errors name the file."""
    desc = load_cell(config)  # layered over the defaults, bounded (cellspec.loader)
    text = None
    file = "palletizer.il"
    if program is not None:
        text = read_text_file(program, what="program")
        file = str(program)
    return Cell(desc, program=text, program_file=file)


def access_policy(args: argparse.Namespace) -> AccessPolicy:
    return AccessPolicy(
        allow_from=args.allow_from, read_only=args.read_only, writable=WriteScope(args.writable)
    )


def warn_if_open(role: str, args: argparse.Namespace) -> None:
    """One warning line when the Modbus face listens beyond loopback with no access control."""
    if not _is_loopback(args.host) and access_policy(args).is_open:
        print(f"palletizer {role}: warning: listening on {args.host} with no access control: "
              "any client that reaches it may write any device (see --allow-from, --read-only, "
              "--writable)", file=sys.stderr, flush=True)  # fmt: skip


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a name: it may resolve to anything


async def _serve_until_signal(
    runtime: CellRuntime, args: argparse.Namespace, cell: Cell, store: StateStore | None
) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in STOP_SIGNALS:
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)

    def listening(address: tuple[str, int]) -> None:
        speed = "max" if runtime.speed is None else f"{runtime.speed:g}x"
        scan_ms = runtime.core.scan_period_ns / 1e6
        print(f"palletizer emulator: Modbus TCP on {address[0]}:{address[1]}, speed {speed}, "
              f"scan {scan_ms:g} ms (Ctrl-C stops)", flush=True)  # fmt: skip

    def stopped(stats: ServerStats) -> None:
        late_ms = runtime.stats.max_late_ns / 1e6
        print(f"palletizer emulator: served {stats.requests_served} Modbus requests, "
              f"longest END service {stats.max_end_ns / 1e6:.3f} ms "
              f"({stats.max_end_cpu_ns / 1e6:.3f} ms CPU), "
              f"{stats.ends_cut_by_budget} ENDs left work for the next scan, "
              f"scans late by up to {late_ms:.3f} ms", flush=True)  # fmt: skip

    task = asyncio.create_task(
        serve(runtime, host=args.host, port=args.port, station=args.station,
              access=access_policy(args), idle_timeout_s=args.idle_timeout,
              max_connections=args.max_connections, on_listening=listening,
              on_stopped=stopped),
        name="emulator",
    )  # fmt: skip
    waiter = asyncio.create_task(stop.wait(), name="stop-signal")
    tasks = {task, waiter}
    edge = mqtt_edge(args, cell, service="emulator")
    if edge is not None:
        tasks.add(asyncio.create_task(edge.run(), name="mqtt"))
    saver = None
    if store is not None:
        saver = asyncio.create_task(store.run(cell), name="state-store")
    done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    for t in tasks:
        t.cancel()
    for t in tasks:
        with contextlib.suppress(asyncio.CancelledError):
            await t
    if saver is not None:  # after the server: its last writes are in the final save
        saver.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await saver
    print_mqtt_summary("emulator", edge)
    if task in done and task.exception() is not None:
        raise task.exception()  # type: ignore[misc]


def run_emulator(args: argparse.Namespace) -> int:
    cell = build_cell(args.config, args.program)
    store = None
    if args.state_dir is not None:
        store = StateStore(args.state_dir, interval_ms=args.state_interval_ms)
        if store.restore_into(cell):
            print(f"palletizer emulator: latched devices restored from {store.path}; "
                  "homing is required", flush=True)  # fmt: skip
    runtime = CellRuntime(cell, speed=args.speed)
    warn_if_open("emulator", args)
    logging.basicConfig(level=logging.WARNING, format="palletizer emulator: %(message)s")
    try:
        with asyncio.Runner(loop_factory=precise_event_loop) as runner:
            runner.run(_serve_until_signal(runtime, args, cell, store))
    except OSError as exc:
        print(f"palletizer emulator: error: cannot listen on {args.host}:{args.port}: {exc}",
              file=sys.stderr)  # fmt: skip
        return 2
    print(f"palletizer emulator: stopped after {cell.now_ns / 1e9:.3f} s of virtual time, "
          f"{cell.scans} scans", flush=True)  # fmt: skip
    return 0
