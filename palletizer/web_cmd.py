"""`palletizer web`: the live web view (hmi/web.py) on http://HOST:PORT.

    palletizer web [--port 8080] [--plc-host H --plc-port P]     # an HMI for a running PLC
    palletizer web --emulator [--speed FACTOR|max] [--config F]  # with a cell in this process

With --emulator the cell runs in this process, served on a free loopback Modbus port that the
page's HMI connects to like any other client, and the fault table's buttons are enabled
(faults are applied at the END of a scan, between two scans, where a Modbus write lands).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
from collections import deque
from collections.abc import Callable
from pathlib import Path

from aiohttp import web

from cellspec.loader import load_cell
from emulator.cell import Cell
from hmi.web import WebView, make_app
from palletizer.args import boxes, speed_factor, whole_number
from palletizer.hil.faults import FAULTS, apply_fault
from protocols.modbus_server import ModbusServer
from protocols.pacing import CellRuntime, precise_event_loop


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="web listen address (default 127.0.0.1)")
    p.add_argument(
        "--port",
        type=whole_number("--port", low=0, high=65535),
        default=8080,
        help="web port (default 8080; 0 = any free port)",
    )
    p.add_argument("--plc-host", default="127.0.0.1", help="the PLC's Modbus TCP host")
    p.add_argument(
        "--plc-port",
        type=whole_number("--plc-port", low=1, high=65535),
        default=5020,
        help="the PLC's Modbus TCP port (default 5020)",
    )
    p.add_argument(
        "--emulator",
        action="store_true",
        help="run the virtual cell in this process (and allow faults)",
    )
    p.add_argument(
        "--speed",
        type=speed_factor,
        default=1.0,
        metavar="FACTOR|max",
        help="with --emulator: virtual time per wall time (default 1)",
    )
    p.add_argument("--config", type=Path, default=None, help="cell description TOML")
    p.add_argument("--boxes", type=boxes, default=None, help="boxes of the job (default all)")


async def _main(args: argparse.Namespace) -> None:
    desc = load_cell(args.config)
    stack = contextlib.AsyncExitStack()
    async with stack:
        plc_host, plc_port = args.plc_host, args.plc_port
        hook: Callable[[str, str | None], None] | None = None
        faults: dict[str, bool] = {}
        runtime: asyncio.Task[None] | None = None
        if args.emulator:
            cell = Cell(desc)
            server = await stack.enter_async_context(ModbusServer(cell, port=0))
            plc_host, plc_port = server.address
            pending: deque[Callable[[], None]] = deque()

            def end_service() -> None:
                while pending:
                    pending.popleft()()

            cell.end_services.append(end_service)

            def hook(name: str, axis: str | None) -> None:
                pending.append(lambda: apply_fault(cell, name, axis))

            faults = {f.name: f.takes_axis for f in FAULTS.values()}
            runtime = asyncio.create_task(CellRuntime(cell, speed=args.speed).run(), name="cell")
        view = WebView(
            desc,
            plc_host=plc_host,
            plc_port=plc_port,
            faults=faults,
            fault_hook=hook,
            boxes=args.boxes,
        )
        runner = web.AppRunner(make_app(view), access_log=None, shutdown_timeout=1.0)
        await runner.setup()
        stack.push_async_callback(runner.cleanup)
        site = web.TCPSite(runner, args.host, args.port)
        await site.start()
        port = int(runner.addresses[0][1])  # the bound port (--port 0 picks a free one)
        where = f"PLC {plc_host}:{plc_port}" + (" (emulator in process)" if args.emulator else "")
        print(f"palletizer web: http://{args.host}:{port}/ for {where} (Ctrl-C stops)", flush=True)
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.add_signal_handler(sig, stop.set)
        await stop.wait()
        if runtime is not None:  # first: a late paced cell would keep the loop busy
            runtime.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await runtime


def run_web(args: argparse.Namespace) -> int:
    with asyncio.Runner(loop_factory=precise_event_loop) as runner:
        runner.run(_main(args))
    print("palletizer web: stopped", flush=True)
    return 0
