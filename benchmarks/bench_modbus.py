"""Modbus TCP throughput and latency: our server (while its core scans) against plain pymodbus.

Each server runs in its own process; the clients run in this process on raw sockets (to
measure the servers, not a client library). Workload: read 10 holding registers (FC03 at
address 1000), one connection sequential, then N connections concurrent (one request in flight
on each). Ours serves requests at END of scan, so one sequential connection is bounded by
one request per scan; the report gives the fraction of that bound reached.

    python benchmarks/bench_modbus.py [--quick] [--seconds 5] [--clients 16] [--scan-ms 1]
        [--cell]                  # serve the real cell (palletizer.serve.build_cell) instead
        [--core module:factory]   # or any callable returning a Scannable
        [--speed 1.0|free] [--loop precise|default] [--rounds 3]
"""

from __future__ import annotations

import argparse
import asyncio
import importlib
import logging
import os
import selectors
import socket
import statistics
import struct
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

REQUEST = bytes.fromhex("0000 0006 01 03 03E8 000A")  # D1000-D1009; after the transaction id
RESPONSE_LEN = 7 + 2 + 20


# ---- servers (child processes) ----


def _serve_ours(
    port: int, scan_ns: int, core_spec: str | None, speed: float | None, loop: str
) -> None:
    from protocols.modbus_server import ModbusServer
    from protocols.pacing import CellRuntime, CountingCore, Scannable, precise_event_loop

    core: Scannable
    if core_spec == "cell":
        from palletizer.serve import build_cell

        core = build_cell(None, None)  # the packaged cell description and palletizer.il
    elif core_spec:
        module, _, name = core_spec.partition(":")
        core = getattr(importlib.import_module(module), name)()
    else:
        core = CountingCore(scan_period_ns=scan_ns)

    async def main() -> None:
        async with ModbusServer(core, port=port) as server:
            print(f"READY {server.address[1]}", flush=True)
            await CellRuntime(core, speed=speed).run()

    factory = precise_event_loop if loop == "precise" else None
    with asyncio.Runner(loop_factory=factory) as runner:
        runner.run(main())


def _serve_pymodbus(port: int) -> None:
    from pymodbus.server import ModbusTcpServer
    from pymodbus.simulator import DataType, SimData, SimDevice

    logging.disable(logging.WARNING)
    device = SimDevice(
        id=0, simdata=[SimData(address=0, count=2000, values=0, datatype=DataType.REGISTERS)]
    )

    async def main() -> None:
        server = ModbusTcpServer(device, address=("127.0.0.1", port))
        task = asyncio.create_task(server.serve_forever())
        await asyncio.sleep(0.5)
        print(f"READY {port}", flush=True)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - pymodbus prints on disconnects
        await task

    asyncio.run(main())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_server(kind: str, args: argparse.Namespace) -> tuple[subprocess.Popen[str], int]:
    port = _free_port()
    cmd = [sys.executable, __file__, "--serve", kind, "--port", str(port)]
    cmd += ["--scan-ms", str(args.scan_ms), "--speed", args.speed, "--loop", args.loop]
    cmd += ["--core", args.core] if args.core else []
    quiet = subprocess.DEVNULL if kind == "pymodbus" else None  # its debug prints
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=quiet, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if not line.startswith("READY"):
        proc.kill()
        raise RuntimeError(f"{kind} server did not start: {line!r}")
    return proc, int(line.split()[1])


# ---- clients (this process, raw sockets) ----


@dataclass
class Result:
    requests: int
    seconds: float
    latencies_ns: list[int]
    errors: int

    def add(self, other: Result) -> None:
        self.requests += other.requests
        self.seconds += other.seconds
        self.latencies_ns += other.latencies_ns
        self.errors += other.errors

    @property
    def rate(self) -> float:
        return self.requests / self.seconds

    def pct_ms(self, q: float) -> float:
        if not self.latencies_ns:
            return float("nan")
        ordered = sorted(self.latencies_ns)
        return ordered[min(len(ordered) - 1, int(q * len(ordered)))] / 1e6


def _good(response: bytes, tid: int) -> bool:
    """Right transaction id, FC03, and all 10 registers from one scan (equal counts)."""
    values = response[9:RESPONSE_LEN]
    return (
        response[:2] == struct.pack(">H", tid)
        and response[7] == 0x03
        and (values == values[:2] * 10)
    )


def _connect(port: int) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", port), timeout=5.0)  # a hang fails, loudly
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def sequential(port: int, seconds: float, warmup_s: float) -> Result:
    s = _connect(port)
    lat: list[int] = []
    errors = tid = 0
    clock = time.perf_counter_ns
    start = clock()
    measure_from = start + int(warmup_s * 1e9)
    end = measure_from + int(seconds * 1e9)
    while True:
        tid = (tid + 1) & 0xFFFF
        t = clock()
        if t >= end:
            break
        s.sendall(struct.pack(">H", tid) + REQUEST)
        buf = b""
        while len(buf) < RESPONSE_LEN:
            chunk = s.recv(RESPONSE_LEN - len(buf))
            if not chunk:
                raise ConnectionError("server closed the connection")
            buf += chunk
            if len(buf) >= 9 and buf[7] & 0x80:
                break
        done = clock()
        if done >= measure_from:
            lat.append(done - t)
            errors += not _good(buf, tid)
    s.close()
    return Result(len(lat), seconds, lat, errors)


@dataclass
class _Conn:
    sock: socket.socket
    tid: int = 0
    sent_ns: int = 0
    buffer: bytes = b""


def concurrent(port: int, clients: int, seconds: float, warmup_s: float) -> Result:
    sel = selectors.DefaultSelector()
    clock = time.perf_counter_ns
    conns: dict[socket.socket, _Conn] = {}
    for _ in range(clients):
        s = _connect(port)
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ)
        conns[s] = _Conn(s)
    lat: list[int] = []
    errors = 0
    start = clock()
    measure_from = start + int(warmup_s * 1e9)
    end = measure_from + int(seconds * 1e9)
    for c in conns.values():
        c.sent_ns = clock()
        c.sock.send(struct.pack(">H", c.tid) + REQUEST)
    while clock() < end:
        for key, _ in sel.select(1.0):
            c = conns[key.fileobj]  # type: ignore[index]
            buf = c.buffer + c.sock.recv(4096)
            while len(buf) >= RESPONSE_LEN:
                now = clock()
                if now >= measure_from:
                    lat.append(now - c.sent_ns)
                    errors += not _good(buf, c.tid)
                buf = buf[RESPONSE_LEN:]
                c.tid = (c.tid + 1) & 0xFFFF
                c.sent_ns = clock()
                c.sock.send(struct.pack(">H", c.tid) + REQUEST)
            c.buffer = buf
    for s in conns:
        s.close()
    return Result(len(lat), seconds, lat, errors)


def read_scan_count(port: int) -> int:
    """CountingCore's 32-bit scan count, D1010 (low) and D1011 (high)."""
    s = _connect(port)
    s.sendall(bytes.fromhex("0001 0000 0006 01 03 03F2 0002"))
    buf = b""
    while len(buf) < 13:
        chunk = s.recv(64)
        if not chunk or (len(buf + chunk) >= 9 and (buf + chunk)[7] != 0x03):
            raise RuntimeError(f"scan count read failed: {(buf + chunk).hex()}")
        buf += chunk
    s.close()
    return int.from_bytes(buf[11:13] + buf[9:11], "big")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1 s per measurement")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--clients", type=int, default=16)
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds per server")
    parser.add_argument("--scan-ms", type=float, default=1.0)
    parser.add_argument("--core", default=None, help="module:factory returning a Scannable")
    parser.add_argument(
        "--cell", action="store_true", help="serve the real cell (palletizer.serve)"
    )
    parser.add_argument("--speed", default="1.0", help="our runtime's speed factor, or 'free'")
    parser.add_argument(
        "--loop", choices=["precise", "default"], default="precise", help="our event loop"
    )
    parser.add_argument("--serve", choices=["ours", "pymodbus"], help=argparse.SUPPRESS)
    parser.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    scan_ns = round(args.scan_ms * 1e6)
    if args.cell:
        args.core = "cell"
    if args.serve == "ours":
        speed = None if args.speed == "free" else float(args.speed)
        return _serve_ours(args.port, scan_ns, args.core, speed, args.loop)
    if args.serve == "pymodbus":
        return _serve_pymodbus(args.port)
    seconds = 1.0 if args.quick else args.seconds
    if args.quick:
        args.rounds = 1
    warmup = 0.2 if args.quick else 0.5

    # Measurements alternate between the servers in rounds, so a noisy neighbour on the
    # machine hits both alike; only the measured server runs (our core's scanning would
    # otherwise take CPU from pymodbus).
    kinds = ("ours", "pymodbus")
    results: dict[str, dict[str, Result]] = {
        kind: {"sequential": Result(0, 0.0, [], 0), "concurrent": Result(0, 0.0, [], 0)}
        for kind in kinds
    }
    per_round: list[float] = []
    scans: list[float] = []
    counting = not args.core
    for _ in range(args.rounds):
        rates = {}
        for kind in kinds:
            proc, port = start_server(kind, args)
            try:
                c0, t0 = (
                    (read_scan_count(port) if counting and kind == "ours" else 0),
                    time.perf_counter(),
                )
                results[kind]["sequential"].add(sequential(port, seconds, warmup))
                r = concurrent(port, args.clients, seconds, warmup)
                results[kind]["concurrent"].add(r)
                rates[kind] = r.rate
                if counting and kind == "ours":
                    scans.append((read_scan_count(port) - c0) / (time.perf_counter() - t0))
            finally:
                proc.terminate()
                proc.wait(5)
        per_round.append(rates["ours"] / rates["pymodbus"])
    scans_per_s = statistics.fmean(scans) if scans else float("nan")

    print(f"read 10 holding registers; {args.rounds} x {seconds:.1f} s", end=" ")
    print(f"per mode and server; scan {args.scan_ms} ms;", end=" ")
    print(f"our runtime speed {args.speed}, {args.loop} loop; {args.clients} connections")
    print(f"{'server':10} {'mode':12} {'req/s':>9} {'p50 ms':>8} {'p99 ms':>8} {'errors':>6}")
    for kind, by_mode in results.items():
        for mode, r in by_mode.items():
            line = f"{kind:10} {mode:12} {r.rate:9.0f} {r.pct_ms(0.5):8.3f} {r.pct_ms(0.99):8.3f}"
            print(f"{line} {r.errors:6d}")
    ours, base = results["ours"], results["pymodbus"]
    ratio = ours["concurrent"].rate / base["concurrent"].rate
    p99 = ours["concurrent"].pct_ms(0.99)
    if args.speed == "free":
        print(f"ours, scans/s while measured: {scans_per_s:.0f} (free-running)")
        print("sequential: no per-scan bound when free-running (requests wait one batch)")
    else:
        bound = float(args.speed) * 1e9 / scan_ns  # scans per wall second when paced
        print(f"ours, scans/s while measured: {scans_per_s:.0f} (nominal {bound:.0f})")
        fraction = ours["sequential"].rate / bound
        print(f"sequential: {fraction:.1%} of the 1-request-per-scan bound (target >= 90%)")
        cap = args.clients * bound
        print(
            f"{args.clients} concurrent: {ours['concurrent'].rate / cap:.1%} of its bound", end=""
        )
        print(f" {cap:.0f} req/s ({args.clients} connections x 1 request per scan)")
    print(
        f"sequential ratio ours/pymodbus: {ours['sequential'].rate / base['sequential'].rate:.2f}"
    )
    print(f"{args.clients} concurrent throughput ratio ours/pymodbus: {ratio:.2f} (target >= 1.0)")
    print("  per round: " + ", ".join(f"{x:.2f}" for x in per_round))
    print(f"{args.clients} concurrent p99: {p99:.3f} ms (target <= {args.scan_ms + 1:.3f} ms)")
    print(f"p99 ratio ours/pymodbus: {p99 / base['concurrent'].pct_ms(0.99):.2f}")


if __name__ == "__main__":
    main()
