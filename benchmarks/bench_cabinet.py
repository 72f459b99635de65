"""MQTT telemetry in the cabinet: six service processes on the field link, with and without it.

Used by bench_mqtt.py (its part 3): `palletizer plc --speed max` (lockstep: the clock runs as
fast as the field answers) and its five field services (`drive --axis x|y|z|w`,
`mechanics`), all on loopback; the HMI's job (home + `boxes`) over Modbus TCP. The cell's
speed is virtual time (the plc's health probe, `now_ns=`) over wall time for the job; the
messages are what the six edges say they published when they stop (SIGTERM), over the wall
time from the clock's start to the stop; the broker's CPU is its utime + stime (/proc) over
the same span, as a share of one core.
"""

from __future__ import annotations

import asyncio
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cellspec.loader import load_cell
from hmi.client import PlcClient
from hmi.job import run_job
from hmi.links import ModbusLink
from hmi.plan import plan_job
from tests.helpers.e2e import read_line
from tests.helpers.services import BANNER, SEPARATE, cli, start_service, stop

TICKS_S = os.sysconf("SC_CLK_TCK")
PUBLISHED = re.compile(r"MQTT telemetry: (\d+) published, (\d+) dropped")


def cpu_s(pid: int) -> float:
    """utime + stime of a process, seconds (from /proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS_S


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def probe(port: int) -> str:
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        return s.makefile().readline()


def now_ns(port: int) -> int:
    m = re.search(r"now_ns=(\d+)", probe(port))
    assert m is not None
    return int(m[1])


def cabinet_run(
    boxes: int, broker_port: int | None, rate_hz: float, broker_pid: int | None
) -> dict[str, float]:
    """One job in the cabinet: simulated s, wall s, messages published (all six), dropped,
    the broker's CPU s, the wall s from the clock's start to the stop."""
    mqtt: tuple[str, ...] = ()
    if broker_port is not None:
        mqtt = ("--mqtt", f"127.0.0.1:{broker_port}", "--cell", "bench",
                "--telemetry-hz", f"{rate_hz:g}")  # fmt: skip
    health = free_port()
    plc = subprocess.Popen(
        cli("plc", "--port", "0", "--link", "127.0.0.1:0", "--speed", "max",
            "--health-port", str(health), "--log-level", "warning", *mqtt),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    procs = [plc]
    try:
        m = BANNER.search(read_line(plc.stdout, 30.0))
        assert m is not None
        procs += [start_service((*s, *mqtt), m["link"]) for s in SEPARATE]
        while not probe(health).startswith("ok "):
            time.sleep(0.05)
        t_run = time.monotonic()
        c0 = 0.0 if broker_pid is None else cpu_s(broker_pid)
        n0 = now_ns(health)
        job = plan_job(load_cell(), boxes=boxes)

        async def drive() -> None:
            link = ModbusLink(host=m["host"], port=int(m["port"]), timeout_s=30.0)
            async with PlcClient(link, poll_interval_s=0.002) as client:
                await client.home(timeout_s=600)
                await run_job(client, job)

        t0 = time.monotonic()
        asyncio.run(drive())
        wall = time.monotonic() - t0
        sim = (now_ns(health) - n0) / 1e9
        # the plc first: a lockstep plc whose field is all gone never waits, so never gets
        # to its signal handler (seen here; reported); the field services then end, saying so
        outs = [stop(p)[1] for p in procs]
        t_stop = time.monotonic()
        cpu = 0.0 if broker_pid is None else cpu_s(broker_pid) - c0
    finally:
        for p in procs:
            stop(p)
    counts = [PUBLISHED.search(o) for o in outs]
    published = sum(int(c[1]) for c in counts if c)
    dropped = sum(int(c[2]) for c in counts if c)
    edges = len([c for c in counts if c])
    return {"sim": sim, "wall": wall, "published": published, "dropped": dropped,
            "broker_cpu": cpu, "span": t_stop - t_run, "edges": edges}  # fmt: skip


def cabinet_figures(
    boxes: int, rounds: int, broker_port: int, broker_pid: int, rate_hz: float
) -> None:
    best = {"without": 0.0, "with": 0.0}
    last: dict[str, float] = {}
    for _ in range(rounds):  # interleaved, best of each (the machine is shared)
        for label, port in (("without", None), ("with", broker_port)):
            r = cabinet_run(boxes, port, rate_hz, broker_pid if port else None)
            best[label] = max(best[label], r["sim"] / r["wall"])
            if port is not None:
                last = r
    print(f"cabinet: 6 services (plc, 4 drives, mechanics), lockstep on the field link, "
          f"{boxes}-box job (home + job) over Modbus TCP, best of {rounds}:")  # fmt: skip
    print(f"  without telemetry  {best['without']:8.2f} simulated s per wall s")
    print(f"  with telemetry     {best['with']:8.2f} simulated s per wall s "
          f"({rate_hz:g} Hz, every service)")  # fmt: skip
    print(f"  ratio with/without {best['with'] / best['without']:8.3f}")
    span = last["span"]
    print(f"  last with-telemetry run: {int(last['published'])} messages from "
          f"{int(last['edges'])} edges in {span:.1f} s = {last['published'] / span:.1f} "
          f"messages/s ({int(last['dropped'])} dropped); broker CPU "
          f"{100 * last['broker_cpu'] / span:.2f} % of one core")  # fmt: skip
