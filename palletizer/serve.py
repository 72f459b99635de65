"""`palletizer emulator`: the cell, paced against the wall clock, serving Modbus TCP.

    palletizer emulator [--config FILE] [--host H] [--port P] [--speed FACTOR|max]
                        [--program FILE.il] [--station N]
                        [--mqtt HOST:PORT [--cell NAME] [--telemetry-hz HZ] [--allow-faults]]

Ctrl-C (SIGINT) or SIGTERM stops it cleanly: the listening socket closes, open connections
are closed, and the process exits 0.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
from pathlib import Path

from cellspec.errors import ConfigError
from cellspec.loader import load_cell
from emulator.cell import Cell
from palletizer.args import speed_factor, whole_number
from palletizer.mqtt_args import add_mqtt_arguments, mqtt_edge
from protocols.modbus_server import DEFAULT_HOST, DEFAULT_PORT, DEFAULT_STATION, serve
from protocols.pacing import CellRuntime, precise_event_loop


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, default=None,
                   help="cell description TOML (default: the packaged one)")  # fmt: skip
    p.add_argument("--program", type=Path, default=None, metavar="FILE.il",
                   help="PLC program to load instead of the shipped palletizer.il")  # fmt: skip
    p.add_argument("--host", default=DEFAULT_HOST, help=f"listen address (default {DEFAULT_HOST})")
    p.add_argument("--port", type=whole_number("--port", low=0, high=65535), default=DEFAULT_PORT,
                   help=f"Modbus TCP port (default {DEFAULT_PORT}; 0 = any free port)")  # fmt: skip
    p.add_argument("--station", type=whole_number("--station", low=1, high=247),
                   default=DEFAULT_STATION,
                   help=f"Modbus station number 1-247 (default {DEFAULT_STATION})")  # fmt: skip
    p.add_argument("--speed", type=speed_factor, default=1.0, metavar="FACTOR|max",
                   help="virtual time per wall time (default 1); 'max' runs free")  # fmt: skip
    add_mqtt_arguments(p)


def build_cell(config: Path | None, program: Path | None) -> Cell:
    """The cell from a description and (optionally) a user program; errors name the file."""
    desc = load_cell(config)
    text = None
    file = "palletizer.il"
    if program is not None:
        try:
            text = program.read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(
                f"cannot read the program: {exc.strerror}", file=str(program)
            ) from exc
        file = str(program)
    return Cell(desc, program=text, program_file=file)


async def _serve_until_signal(runtime: CellRuntime, args: argparse.Namespace, cell: Cell) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)

    def listening(address: tuple[str, int]) -> None:
        speed = "max" if runtime.speed is None else f"{runtime.speed:g}x"
        scan_ms = runtime.core.scan_period_ns / 1e6
        print(f"palletizer emulator: Modbus TCP on {address[0]}:{address[1]}, speed {speed}, "
              f"scan {scan_ms:g} ms (Ctrl-C stops)", flush=True)  # fmt: skip

    task = asyncio.create_task(
        serve(runtime, host=args.host, port=args.port, station=args.station,
              on_listening=listening),
        name="emulator",
    )  # fmt: skip
    waiter = asyncio.create_task(stop.wait(), name="stop-signal")
    tasks = {task, waiter}
    edge = mqtt_edge(args, cell, service="emulator")
    if edge is not None:
        tasks.add(asyncio.create_task(edge.run(), name="mqtt"))
    done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    for t in tasks:
        t.cancel()
    for t in tasks:
        with contextlib.suppress(asyncio.CancelledError):
            await t
    if edge is not None:
        s = edge.stats
        print(f"palletizer emulator: MQTT telemetry: {s.published} published, {s.dropped} "
              f"dropped, {s.connects} connections; faults: {s.faults_applied} applied, "
              f"{s.faults_refused} refused", flush=True)  # fmt: skip
    if task in done and task.exception() is not None:
        raise task.exception()  # type: ignore[misc]


def run_emulator(args: argparse.Namespace) -> int:
    cell = build_cell(args.config, args.program)
    runtime = CellRuntime(cell, speed=args.speed)
    try:
        with asyncio.Runner(loop_factory=precise_event_loop) as runner:
            runner.run(_serve_until_signal(runtime, args, cell))
    except OSError as exc:
        print(f"palletizer emulator: error: cannot listen on {args.host}:{args.port}: {exc}",
              file=sys.stderr)  # fmt: skip
        return 2
    print(f"palletizer emulator: stopped after {cell.now_ns / 1e9:.3f} s of virtual time, "
          f"{cell.scans} scans", flush=True)  # fmt: skip
    return 0
