"""Lockstep over the field link: the PLC half here, the four drives and the mechanics as five
real `palletizer` service processes on loopback TCP; the 2-box job gives the very state the
in-process Cell gives (the complete snapshot's SHA-256, as benchmarks/fingerprint.py)."""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys

import pytest

from cellspec.loader import load_cell
from emulator.cell import Cell
from protocols.fieldlink import (
    DEVICES,
    VERSION,
    DriveInterval,
    DriveState,
    FieldLinkError,
    FrameReader,
    Hello,
    Welcome,
    encode,
)
from protocols.fieldlink_runtime import LinkedCell
from protocols.fieldlink_station import FieldStation
from tests.helpers.services import SEPARATE, field_services, play_job, stop

BOXES = 2


def test_the_two_box_job_over_five_service_processes_is_bit_identical_to_the_cell() -> None:
    desc = load_cell()
    in_process = play_job(Cell(desc), desc, BOXES)
    linked = LinkedCell(desc)
    try:
        with field_services(linked.address, SEPARATE) as procs:
            linked.start(set(DEVICES))
            over_link = play_job(linked, desc, BOXES)
            assert linked.linked.master.deaths == 0
            assert linked.linked.master.broken_promises == 0  # every promise held
            assert all(p.poll() is None for p in procs)  # every service still running
    finally:
        linked.close()
    assert over_link == in_process


def test_a_station_of_another_version_is_refused_naming_both_versions() -> None:
    desc = load_cell()
    linked = LinkedCell(desc)
    try:
        station = FieldStation(desc, ("x",), version=VERSION + 1)
        with pytest.raises(FieldLinkError) as err:
            linked.loop.run_until_complete(station.run(linked.address))
        message = str(err.value)
        assert message.startswith(f"refused by the plc at {linked.address}: ")
        assert "field link version mismatch: station 127.0.0.1:" in message
        assert f"speaks version {VERSION + 1}, this side speaks version {VERSION}" in message
        assert linked.linked.master.present() == set()
    finally:
        linked.close()


def test_a_second_station_for_the_same_drive_is_refused_and_the_first_keeps_it() -> None:
    desc = load_cell()
    linked = LinkedCell(desc)
    try:
        with field_services(linked.address, (("drive", "--axis", "y"),)) as (first,):
            linked.start({"y"})
            second = subprocess.Popen(
                [sys.executable, "-m", "palletizer.cli", "drive", "--axis", "y",
                 "--link", linked.address],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )  # fmt: skip
            while second.poll() is None:  # (the master answers it on this loop)
                linked.loop.run_until_complete(asyncio.sleep(0.05))
            code, _, err = _wait(second)
            assert code == 2
            assert "devices y already connected" in err
            linked.step(5)  # the first one still answers
            assert linked.linked.master.image.alive["y"]
            assert first.poll() is None
    finally:
        linked.close()


def test_a_service_whose_plc_goes_away_ends_and_never_reconnects() -> None:
    desc = load_cell()
    linked = LinkedCell(desc)
    with field_services(linked.address, (("drive", "--axis", "x"),)) as (proc,):
        linked.start({"x"})
        linked.step(3)
        linked.close()
        code, _, err = stop(proc) if proc.poll() is not None else _wait(proc)
    assert code == 1
    assert "closed the field link" in err


def _wait(proc: subprocess.Popen[str]) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
    return proc.returncode, out, err


def test_an_answer_for_an_interval_not_asked_kills_the_device_and_is_not_applied() -> None:
    """A hand-written station (raw frames on a real socket) answers interval 1 twice: the
    second answer is refused, the connection closed, the drive dead (not moved twice)."""
    desc = load_cell()
    linked = LinkedCell(desc)
    loop = linked.loop
    host, _, port = linked.address.rpartition(":")

    async def rogue() -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
        reader, writer = await asyncio.open_connection(host, int(port))
        writer.write(encode(Hello(VERSION, ("x",))))
        frames = FrameReader()
        while not (got := frames.feed(await reader.read(4096))):
            pass
        assert isinstance(got[0], Welcome)
        writer.write(encode(DriveState(0, 0, (False, True, True, True), 7)))  # join report
        return reader, writer

    try:
        reader, writer = loop.run_until_complete(rogue())
        linked.start({"x"})

        async def answer_twice() -> None:
            step = asyncio.ensure_future(linked.linked.step(1))
            frames = FrameReader()
            while not (got := frames.feed(await asyncio.wait_for(reader.read(4096), 10))):
                pass
            assert isinstance(got[0], DriveInterval) and got[0].seq == 1
            writer.write(encode(DriveState(0, 1, (False, True, True, True), 8)))
            await step
            writer.write(encode(DriveState(0, 1, (False, True, True, True), 9)))
            await asyncio.sleep(0.2)

        loop.run_until_complete(answer_twice())
        image = linked.linked.master.image
        assert image.shafts_enc["x"] == 8  # the one asked-for answer, not the repeat
        assert not image.alive["x"] and image.outputs["x"] == (False, False, False, False)
        assert linked.linked.master.deaths == 1
    finally:
        linked.close()


def test_a_promise_spares_the_wait_and_a_broken_one_is_counted_and_ends_it() -> None:
    """A hand-written station promises (quiet 30, cap 1000, 1 enc per interval) at interval 1:
    the plc scans on through interval 17 without an answer (the frames go out 16 at a time);
    the station then answers interval 2 with other outputs: counted as broken, and interval
    18 is waited for."""
    desc = load_cell()
    linked = LinkedCell(desc)
    loop = linked.loop
    host, _, port = linked.address.rpartition(":")
    ok = (False, False, True, True)  # OP, INP off (moving), ALM, RD on

    async def rogue() -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
        reader, writer = await asyncio.open_connection(host, int(port))
        writer.write(encode(Hello(VERSION, ("x",))))
        frames = FrameReader()
        while not frames.feed(await reader.read(4096)):
            pass
        writer.write(encode(DriveState(0, 0, ok, 7)))  # join report
        return reader, writer

    async def frames_until(reader: asyncio.StreamReader, seq: int) -> list[DriveInterval]:
        got: list[DriveInterval] = []
        frames = FrameReader()
        while not got or got[-1].seq < seq:
            got += frames.feed(await asyncio.wait_for(reader.read(65536), 10))  # type: ignore[arg-type]
        return got

    try:
        reader, writer = loop.run_until_complete(rogue())
        linked.start({"x"})
        master = linked.linked.master

        async def play() -> None:
            step = asyncio.ensure_future(linked.linked.step(1))
            await frames_until(reader, 1)
            writer.write(encode(DriveState(0, 1, ok, 8, False, 30, 1000, 0, 100, 1)))
            await step
            await asyncio.wait_for(linked.linked.step(16), 5)  # no answer needed
            sent = await frames_until(reader, 17)
            assert [f.seq for f in sent] == list(range(2, 18))
            writer.write(encode(DriveState(0, 2, (False, True, True, True), 9)))  # broken
            writer.write(b"".join(encode(DriveState(0, s, ok, 9)) for s in range(3, 18)))
            await asyncio.sleep(0.2)
            assert master.broken_promises == 1
            step = asyncio.ensure_future(linked.linked.step(1))
            await frames_until(reader, 18)
            await asyncio.sleep(0.1)
            assert not step.done()  # interval 18 waits for its answer
            writer.write(encode(DriveState(0, 18, ok, 10)))
            await asyncio.wait_for(step, 5)

        loop.run_until_complete(play())
        assert master.image.shafts_enc["x"] == 10 and master.deaths == 0
    finally:
        writer.close()
        linked.close()
