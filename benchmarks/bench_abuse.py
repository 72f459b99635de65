"""Abuse soak of `palletizer emulator`: fuzzed frames, many connections, a client that never
reads, flooders; an honest client polls all the while and its latency is measured per phase.

    python benchmarks/bench_abuse.py                 # short: 20,000 fuzzed frames, 3 s phases
    python benchmarks/bench_abuse.py --frames 1000000 --seconds 10
    python benchmarks/bench_abuse.py --only never-reader --json

The emulator runs as its own process (the installed `palletizer emulator --port 0`, paced at
1x with 1 ms scans); the honest client runs in another process (sequential FC03 of 10 registers
every 2 ms, reconnecting if its connection is closed); the abusers run here. Printed per phase:
the server's RSS after it, the honest client's requests, p50/p99/max latency and reconnects;
then slots reclaimed (from the server's close log), tracebacks and whether the server is still
alive. Target: honest p99 ≤ 2 scans + 1 ms during every abuse, RSS bounded, 0 crashes.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import multiprocessing
import os
import random
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.helpers.e2e import read_line

HONEST = bytes.fromhex("0000 0006 01 03 0014 000A")  # D20-D29, after the transaction id
READ_125 = bytes.fromhex("0000 0006 01 03 0000 007D")
BANNER = re.compile(r"Modbus TCP on (?P<host>[\d.]+):(?P<port>\d+)")
SERVED = re.compile(
    r"served (?P<n>\d+) Modbus requests, longest END service (?P<end>[\d.]+) ms "
    r"\((?P<cpu>[\d.]+) ms CPU\), "
    r"(?P<cut>\d+) ENDs left work for the next scan, scans late by up to (?P<late>[\d.]+) ms"
)
PHASES = ("baseline", "fuzz", "connections", "never-reader", "flood")
SCAN_MS = 1.0


def adu(tid: int, pdu: bytes, unit: int = 1, pid: int = 0) -> bytes:
    return struct.pack(">HHHB", tid & 0xFFFF, pid, len(pdu) + 1, unit) + pdu


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


# ---- the honest client (own process) ----


def honest_client(host: str, port: int, out: Any, stop: Any) -> None:
    """Poll every 2 ms; send (t_ns, latency_ns) pairs and reconnect times to `out`."""
    samples: list[tuple[int, int]] = []
    reconnects: list[int] = []
    sock: socket.socket | None = None
    tid = 0
    while not stop.is_set():
        try:
            if sock is None:
                sock = socket.create_connection((host, port), timeout=2)
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            tid = (tid + 1) & 0xFFFF
            t0 = time.monotonic_ns()
            sock.sendall(tid.to_bytes(2, "big") + HONEST)
            got = b""
            while len(got) < 29:
                chunk = sock.recv(29 - len(got))
                if not chunk:
                    raise ConnectionError("closed")
                got += chunk
            if got[:2] != tid.to_bytes(2, "big"):
                raise ConnectionError("wrong transaction id")
            samples.append((t0, time.monotonic_ns() - t0))
        except OSError:
            if sock is not None:
                sock.close()
            sock = None
            reconnects.append(time.monotonic_ns())
        time.sleep(0.002)
    out.send((samples, reconnects))


# ---- abusers (asyncio, this process) ----


def random_frame(rng: random.Random, tid: int) -> tuple[bytes, bool]:
    """A fuzzed ADU (valid MBAP length, random PDU) and whether a reply is due."""
    codes = (1, 2, 3, 4, 5, 6, 8, 0x0F, 0x10, 0x11, 0x16, 0x17)
    fn = rng.choice(codes) if rng.random() < 0.7 else rng.randrange(256)
    body = rng.randbytes(rng.choice((4, 4, 4, rng.randrange(0, 253))))
    pid = 0 if rng.random() < 0.98 else rng.randrange(1, 65536)
    return adu(tid, bytes((fn,)) + body[:252], pid=pid), pid == 0


async def fuzz(host: str, port: int, frames: int, rng: random.Random) -> dict[str, int]:
    """`frames` fuzzed frames over 4 pipelined connections; every reply checked."""
    bad = 0
    per_conn = frames // 4

    async def one(n: int) -> None:
        nonlocal bad
        reader, writer = await asyncio.open_connection(host, port)
        expected: asyncio.Queue[tuple[int, int]] = asyncio.Queue(maxsize=64)

        async def check() -> None:
            nonlocal bad
            for _ in range(per_conn):
                tid, fn = await expected.get()
                if tid < 0:
                    return
                head = await reader.readexactly(7)
                rtid, rpid, length, _unit = struct.unpack(">HHHB", head)
                body = await reader.readexactly(length - 1)
                ok = rtid == tid and rpid == 0 and body and body[0] in (fn, fn | 0x80)
                if not ok or (body[0] & 0x80 and (len(body) != 2 or body[1] not in (1, 2, 3, 4))):
                    bad += 1

        checker = asyncio.create_task(check())
        for i in range(per_conn):
            frame, answered = random_frame(rng, i)
            writer.write(frame)
            if answered:
                await expected.put((i & 0xFFFF, frame[7]))
            if i % 64 == 0:
                await writer.drain()
        await expected.put((-1, 0))
        await checker
        writer.close()

    await asyncio.gather(*(one(n) for n in range(4)))
    # and a few broken streams (impossible lengths): each must be closed, nobody else hurt
    for length in (0, 1, 255, 0xFFFF):
        reader, writer = await asyncio.open_connection(host, port)
        writer.write(struct.pack(">HHHB", 1, 0, length, 1) + bytes(8))
        closed = await asyncio.wait_for(reader.read(1), 5) == b""
        bad += 0 if closed else 1
        writer.close()
    return {"frames": per_conn * 4, "bad_replies": bad}


async def connections(host: str, port: int, seconds: float) -> dict[str, int]:
    """64, then 256 connections that never send (idle or vanished peers)."""
    opened = 0
    socks: list[socket.socket] = []
    for target in (64, 256):
        while len(socks) < target:
            s = socket.socket()
            s.setblocking(False)
            with contextlib.suppress(BlockingIOError):
                s.connect((host, port))
            socks.append(s)
            opened += 1
            await asyncio.sleep(0.002)
        await asyncio.sleep(seconds / 2)
    for s in socks:
        s.close()
    return {"opened": opened}


async def never_reader(host: str, port: int, seconds: float) -> dict[str, int]:
    """Pipeline FC03 qty 125 (257-byte replies) as fast as the kernel takes, never reading."""
    s = socket.socket()
    s.connect((host, port))
    s.setblocking(False)
    stream = b"".join(adu(i, READ_125[5:]) for i in range(4096))
    sent = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            sent += s.send(stream[sent % len(stream) :])
        except BlockingIOError:
            await asyncio.sleep(0.001)
    s.close()
    return {"request_bytes_sent": sent}


async def flood(host: str, port: int, seconds: float, clients: int = 16) -> dict[str, int]:
    """`clients` connections pipelining 64 requests each and reading; then 60 clients that
    each send one 256 KiB segment (21,845 requests) and leave at once."""
    replies = 0
    end = time.monotonic() + seconds

    async def one() -> None:
        nonlocal replies
        reader, writer = await asyncio.open_connection(host, port)
        batch = b"".join(adu(i, HONEST[5:]) for i in range(64))
        while time.monotonic() < end:
            writer.write(batch)
            await reader.readexactly(29 * 64)
            replies += 64
        writer.close()

    await asyncio.gather(*(one() for _ in range(clients)))
    segment = b"".join(adu(i, HONEST[5:]) for i in range(21845))
    for _ in range(60):
        _, writer = await asyncio.open_connection(host, port)
        writer.write(segment)
        await writer.drain()
        writer.close()
    await asyncio.sleep(seconds / 2)  # the honest client must be served right after
    return {"replies": replies, "segments_abandoned": 60}


# ---- the run ----


def percentile(values: list[int], q: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] / 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--frames", type=int, default=20_000, help="fuzzed frames (1000000: long)")
    ap.add_argument("--seconds", type=float, default=3.0, help="length of each other phase")
    ap.add_argument("--only", choices=PHASES, action="append", help="run only these phases")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    phases = args.only or list(PHASES)
    exe = shutil.which("palletizer") or sys.exit("bench_abuse: `palletizer` is not installed")
    proc = subprocess.Popen(
        [exe, "emulator", "--port", "0", "--speed", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    m = BANNER.search(read_line(proc.stdout, 30))
    if m is None:
        proc.kill()
        sys.exit(f"bench_abuse: the emulator did not start: {proc.communicate()[1]}")
    host, port = m["host"], int(m["port"])
    report: dict[str, Any] = {"rss_start_kib": rss_kib(proc.pid), "phases": {}}
    parent, child = multiprocessing.Pipe()
    stop = multiprocessing.Event()
    honest = multiprocessing.Process(target=honest_client, args=(host, port, child, stop))
    honest.start()
    time.sleep(0.5)
    rng = random.Random(args.seed)
    windows: dict[str, tuple[int, int]] = {}
    runs: dict[str, Callable[[], Coroutine[Any, Any, dict[str, int]]]] = {
        "baseline": lambda: asyncio.sleep(args.seconds, {}),
        "fuzz": lambda: fuzz(host, port, args.frames, rng),
        "connections": lambda: connections(host, port, args.seconds),
        "never-reader": lambda: never_reader(host, port, args.seconds),
        "flood": lambda: flood(host, port, args.seconds),
    }
    for name in phases:
        t0 = time.monotonic_ns()
        result = asyncio.run(runs[name]())
        windows[name] = (t0, time.monotonic_ns())
        report["phases"][name] = {**result, "rss_after_kib": rss_kib(proc.pid)}
        time.sleep(0.2)
    stop.set()
    samples, reconnects = parent.recv()
    honest.join(10)
    alive = proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    try:
        out, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    served = SERVED.search(out)
    for name, (t0, t1) in windows.items():
        lat = [dt for t, dt in samples if t0 <= t < t1]
        report["phases"][name].update(
            honest_requests=len(lat),
            honest_p50_ms=percentile(lat, 0.5),
            honest_p99_ms=percentile(lat, 0.99),
            honest_max_ms=percentile(lat, 1.0),
            honest_reconnects=sum(t0 <= t < t1 for t in reconnects),
        )
    report.update(
        rss_end_kib=report["phases"][phases[-1]]["rss_after_kib"],
        slots_reclaimed=err.count("slot reclaimed"),
        tracebacks=err.count("Traceback"),
        server_alive_at_end=alive,
        exit_status=proc.returncode,
        target_p99_ms=2 * SCAN_MS + 1,
        server_requests_served=int(served["n"]) if served else None,
        server_longest_end_ms=float(served["end"]) if served else None,
        server_longest_end_cpu_ms=float(served["cpu"]) if served else None,
        server_ends_cut_by_budget=int(served["cut"]) if served else None,
        server_scans_late_max_ms=float(served["late"]) if served else None,
        cpus=os.cpu_count(),
    )
    if args.json:
        print(json.dumps(report))
    else:
        print(f"palletizer emulator, 1 ms scan, speed 1; {os.cpu_count()} CPUs")
        print(f"RSS at start {report['rss_start_kib'] / 1024:.1f} MiB")
        print("phase         | honest n | p50 ms | p99 ms | max ms | reconn | RSS after | detail")
        for name in phases:
            p = report["phases"][name]
            detail = {k: v for k, v in p.items() if not k.startswith(("honest", "rss"))}
            print(
                f"{name:13} | {p['honest_requests']:8} | {p['honest_p50_ms']:6.2f} | "
                f"{p['honest_p99_ms']:6.2f} | {p['honest_max_ms']:6.2f} | "
                f"{p['honest_reconnects']:6} | {p['rss_after_kib'] / 1024:6.1f} MiB | {detail}"
            )
        print(
            f"target p99 ≤ {report['target_p99_ms']:.0f} ms; slots reclaimed "
            f"{report['slots_reclaimed']}; tracebacks {report['tracebacks']}; server alive "
            f"{alive}, exit status {proc.returncode}"
        )
        print(
            f"server side: {report['server_requests_served']} requests served, longest END "
            f"service {report['server_longest_end_ms']} ms wall, "
            f"{report['server_longest_end_cpu_ms']} ms CPU (budget {0.2 * SCAN_MS:g} ms + one "
            f"request), {report['server_ends_cut_by_budget']} ENDs cut by the budget, scans late "
            f"by up to {report['server_scans_late_max_ms']} ms (the machine's load included)"
        )
    return 0 if alive and report["tracebacks"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
