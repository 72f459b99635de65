"""Field services as real subprocesses (`python -m palletizer.cli drive ...`) for the field
link tests and benchmarks: started against a master's address, stopped (or killed) by pid."""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import json
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from pyModbusTCP.client import ModbusClient

from cellspec.description import CellDescription
from hmi.client import PlcClient
from hmi.job import run_job
from hmi.links import LockstepLink
from hmi.plan import plan_job
from protocols.fieldlink_runtime import LinkedCell
from tests.helpers.e2e import read_line

SEPARATE = (
    ("drive", "--axis", "x"),
    ("drive", "--axis", "y"),
    ("drive", "--axis", "z"),
    ("drive", "--axis", "w"),
    ("mechanics",),
)
ONE_STATION = (("mechanics", "--drives", "x,y,z,w"),)
STOP_TIMEOUT_S = 10.0
BANNER = re.compile(r"Modbus TCP on (?P<host>[\d.]+):(?P<port>\d+), field link on (?P<link>\S+),")


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "palletizer.cli", *args]


@dataclass
class Plc:
    proc: subprocess.Popen[str]
    modbus: ModbusClient
    link: str
    port: int


@contextlib.contextmanager
def running_plc(*args: str) -> Iterator[Plc]:
    """`palletizer plc` on free ports (Modbus, field link) with a pyModbusTCP client to it."""
    link = () if "--link" in args else ("--link", "127.0.0.1:0")
    proc = subprocess.Popen(
        cli("plc", "--port", "0", "--log-level", "warning", *link, *args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = read_line(proc.stdout, 20.0)
        m = BANNER.search(line)
        assert m is not None, (line, proc.stderr.read() if proc.poll() is not None else "")
        client = ModbusClient(host=m["host"], port=int(m["port"]), timeout=3.0)
        yield Plc(proc, client, m["link"], int(m["port"]))
        client.close()
    finally:
        stop(proc)


def start_service(args: tuple[str, ...], link: str) -> subprocess.Popen[str]:
    """One field service joining the master at `link`."""
    return subprocess.Popen(
        [sys.executable, "-m", "palletizer.cli", *args, "--link", link, "--log-level", "warning"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def stop(proc: subprocess.Popen[str]) -> tuple[int, str, str]:
    """SIGTERM, then wait; (exit status, stdout, stderr). Killed if it does not stop."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        out, err = proc.communicate(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, out, err


@contextlib.contextmanager
def field_services(
    link: str, topology: tuple[tuple[str, ...], ...] = SEPARATE
) -> Iterator[list[subprocess.Popen[str]]]:
    """The field services of `topology`, running while the block runs."""
    procs = [start_service(args, link) for args in topology]
    try:
        yield procs
    finally:
        for p in procs:
            stop(p)


class _Awaited:
    """A LinkedCell seen through its async step (the link awaits it on the cell's loop)."""

    def __init__(self, cell: LinkedCell) -> None:
        self._cell = cell

    @property
    def memory(self) -> Any:
        return self._cell.memory

    @property
    def now_ns(self) -> int:
        return self._cell.now_ns

    @property
    def scan_period_ns(self) -> int:
        return self._cell.scan_period_ns

    def step(self, scans: int = 1) -> Any:
        return self._cell.linked.step(scans)


def play_job(cell: Any, desc: CellDescription, boxes: int) -> str:
    """Home, then palletize `boxes` with the HMI's own job runner over the lockstep link (as
    benchmarks/fingerprint.py does); the SHA-256 of the complete snapshot afterwards."""
    job = plan_job(desc, boxes=boxes)

    async def main(stepped: Any) -> None:
        async with PlcClient(LockstepLink(stepped), settle_fraction=0.9) as plc:
            await plc.home()
            await run_job(plc, job)

    if isinstance(cell, LinkedCell):  # steps on its own loop: run the job there, awaiting it
        cell.loop.run_until_complete(main(_Awaited(cell)))
    else:
        asyncio.run(main(cell))
    blob = json.dumps(cell.snapshot(), sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()
