"""MQTT telemetry: what it publishes, what it costs the broker, and what it costs the cell.

Runs a real mosquitto on a free loopback port, then in this process the cell (free-running or
paced), the HMI job over loopback Modbus TCP, and the MQTT edge (protocols/mqtt.py):

1. the cell's speed (simulated s per wall s, free-running) on the same job without and with
   telemetry at --rate-hz, and the ratio (the cost of telemetry);
2. paced at --speed for the job: messages per wall second published, and the broker's CPU
   (its utime + stime from /proc over the run, as a share of one core);
3. the cabinet: six service processes (palletizer plc, drive x|y|z|w, mechanics) in lockstep
   (--speed max) on the field link, the job driven over Modbus TCP, without and then with
   every service publishing at --rate-hz (interleaved rounds, best of each): the cell's speed
   both ways and their ratio, the messages per wall second all six published, and the
   broker's CPU over the with-telemetry run (bench_cabinet.py).

    python benchmarks/bench_mqtt.py [--quick] [--boxes 2] [--rate-hz 10] [--speed 10]
                                    [--no-cabinet]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_cabinet import cabinet_figures, cpu_s

from cellspec.loader import load_cell
from emulator.cell import Cell
from hmi.client import PlcClient
from hmi.job import run_job
from hmi.links import ModbusLink
from hmi.plan import plan_job
from protocols.cell_telemetry import CellFaults, CellTelemetry
from protocols.modbus_server import ModbusServer
from protocols.mqtt import MqttEdge
from protocols.pacing import CellRuntime, precise_event_loop

TOPICS = len(CellTelemetry(Cell()).sample()) + 1  # and the edge's counters


@contextlib.contextmanager
def mosquitto() -> object:
    with tempfile.TemporaryDirectory() as tmp, socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.close()
        conf = Path(tmp) / "m.conf"
        conf.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\npersistence false\n")
        proc = subprocess.Popen(["mosquitto", "-c", str(conf)], stderr=subprocess.DEVNULL)
        for _ in range(200):
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port)):
                break
            time.sleep(0.02)
        try:
            yield proc, port
        finally:
            proc.terminate()
            proc.wait()


async def job_run(
    boxes: int, speed: float | None, port: int | None, rate_hz: float
) -> tuple[float, float, int]:
    """(simulated s, wall s, messages published) for home + the job."""
    desc = load_cell()
    job = plan_job(desc, boxes=boxes)
    cell = Cell(desc)
    runtime = CellRuntime(cell, speed=speed)
    edge = None
    if port is not None:
        edge = MqttEdge(host="127.0.0.1", port=port, cell="bench", service="emulator",
                        source=CellTelemetry(cell), fault_target=CellFaults(cell),
                        rate_hz=rate_hz)  # fmt: skip
    poll_s = 0.001 if speed is None else cell.scan_period_ns / 1e9 / speed
    t0 = time.monotonic()
    async with ModbusServer(cell, host="127.0.0.1", port=0) as server:
        tasks = [asyncio.create_task(runtime.run(), name="cell")]
        if edge is not None:
            tasks.append(asyncio.create_task(edge.run(), name="mqtt"))
        try:
            host, mport = server.address
            async with PlcClient(ModbusLink(host=host, port=mport), poll_interval_s=poll_s) as plc:
                await plc.home(timeout_s=600)
                await run_job(plc, job)
        finally:
            for t in tasks:
                t.cancel()
            for t in tasks:
                with contextlib.suppress(asyncio.CancelledError):
                    await t
    wall = time.monotonic() - t0
    return cell.now_ns / 1e9, wall, 0 if edge is None else edge.stats.published


def run(coro: object) -> tuple[float, float, int]:
    with asyncio.Runner(loop_factory=precise_event_loop) as r:
        return r.run(coro)  # type: ignore[arg-type]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 box, 1 round")
    ap.add_argument("--boxes", type=int, default=2)
    ap.add_argument("--rate-hz", type=float, default=10.0)
    ap.add_argument("--speed", type=float, default=10.0, help="pace of the messages/s run")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--no-cabinet", action="store_true", help="skip the six-service run")
    a = ap.parse_args()
    boxes, rounds = (1, 1) if a.quick else (a.boxes, a.rounds)
    with mosquitto() as (broker, port):
        best = {"without": 0.0, "with": 0.0}
        for _ in range(rounds):  # interleaved, best of each (the machine is shared)
            for label, p in (("without", None), ("with", port)):
                sim, wall, _ = run(job_run(boxes, None, p, a.rate_hz))
                best[label] = max(best[label], sim / wall)
        print(f"free-running, {boxes}-box job (home + job), best of {rounds}:")
        print(f"  without telemetry  {best['without']:8.1f} simulated s per wall s")
        print(f"  with telemetry     {best['with']:8.1f} simulated s per wall s "
              f"({a.rate_hz:g} Hz)")  # fmt: skip
        print(f"  ratio with/without {best['with'] / best['without']:8.3f}")
        c0 = cpu_s(broker.pid)  # type: ignore[attr-defined]
        sim, wall, published = run(job_run(boxes, a.speed, port, a.rate_hz))
        broker_cpu = cpu_s(broker.pid) - c0  # type: ignore[attr-defined]
        print(f"paced at {a.speed:g}x, {a.rate_hz:g} Hz: {published} messages in {wall:.1f} s "
              f"= {published / wall:.1f} messages/s ({TOPICS} topics, on change); broker CPU "
              f"{100 * broker_cpu / wall:.2f} % of one core")  # fmt: skip
        if not a.no_cabinet:
            cabinet_figures(boxes, rounds, port, broker.pid, a.rate_hz)  # type: ignore[attr-defined]


if __name__ == "__main__":
    main()
