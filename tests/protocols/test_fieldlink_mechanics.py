"""The mechanics' answers the master does not wait for (protocols/fieldlink_master.py): while
every shaft stays in the band the mechanics reported and the gripper command equals its sensor,
the master runs on without the answer, sends those intervals FLUSH_INTERVALS at a time, and
still checks off every answer in order; a mechanics that stops answering is a dead device.
A hand-written mechanics station (raw frames on a real socket) plays the field."""

from __future__ import annotations

import asyncio

from cellspec.loader import load_cell
from protocols.fieldlink import (
    I64_MAX,
    I64_MIN,
    VERSION,
    Frame,
    FrameReader,
    Hello,
    MechInterval,
    MechState,
    Welcome,
    encode,
)
from protocols.fieldlink_master import FLUSH_INTERVALS
from protocols.fieldlink_runtime import LinkedCell

OPEN = ((I64_MIN, I64_MAX),) * 4  # no switch point anywhere: every answer known
SWITCHES = ((False, False, False),) * 4


class Rogue:
    """A mechanics station: hello, the join report, then only what the test sends."""

    def __init__(self, linked: LinkedCell, bands: tuple[tuple[int, int], ...]) -> None:
        host, _, port = linked.address.rpartition(":")
        self.loop = linked.loop
        self.reader, self.writer = self.loop.run_until_complete(
            asyncio.open_connection(host, int(port))
        )
        self.frames = FrameReader()
        self.writer.write(encode(Hello(VERSION, ("mechanics",))))
        (welcome,) = self.receive(1)
        assert isinstance(welcome, Welcome)
        self.answer(0, bands)

    def answer(self, seq: int, bands: tuple[tuple[int, int], ...] = OPEN) -> None:
        self.writer.write(encode(MechState(seq, SWITCHES, False, 0, bands)))

    def receive(self, n: int) -> list[Frame]:
        async def read() -> list[Frame]:
            got: list[Frame] = []
            while len(got) < n:
                got += self.frames.feed(await asyncio.wait_for(self.reader.read(65536), 10))
            return got

        return self.loop.run_until_complete(read())


def test_known_answers_are_not_waited_for_but_a_silent_mechanics_is_still_dead() -> None:
    linked = LinkedCell(load_cell(), reply_timeout_s=0.3)
    master = linked.linked.master
    try:
        rogue = Rogue(linked, OPEN)
        linked.start({"mechanics"})
        linked.step(FLUSH_INTERVALS)  # never answered, never waited for
        assert master.mechanics_waits == 0 and master.image.alive["mechanics"]
        sent = rogue.receive(FLUSH_INTERVALS)  # in one batch, in order
        assert [f.seq for f in sent if isinstance(f, MechInterval)] == list(
            range(1, FLUSH_INTERVALS + 1)
        )
        linked.loop.run_until_complete(asyncio.sleep(0.4))  # past the reply deadline
        linked.step(FLUSH_INTERVALS)  # the next batch finds the first still unanswered
        assert not master.image.alive["mechanics"]
        assert master.deaths == 1
    finally:
        linked.close()


def test_answers_not_waited_for_are_checked_off_in_order() -> None:
    linked = LinkedCell(load_cell(), reply_timeout_s=5.0)
    master = linked.linked.master
    try:
        rogue = Rogue(linked, OPEN)
        linked.start({"mechanics"})
        linked.step(FLUSH_INTERVALS)
        rogue.receive(FLUSH_INTERVALS)
        for seq in range(1, FLUSH_INTERVALS + 1):
            rogue.answer(seq)
        linked.step(FLUSH_INTERVALS)
        assert master.image.alive["mechanics"] and master.deaths == 0
        rogue.receive(FLUSH_INTERVALS)
        rogue.answer(FLUSH_INTERVALS + 2)  # skips one: not the interval owed next
        linked.loop.run_until_complete(asyncio.sleep(0.2))
        assert not master.image.alive["mechanics"] and master.deaths == 1
    finally:
        linked.close()


def test_a_shaft_outside_its_band_makes_the_master_wait_for_the_answer() -> None:
    """The start position outside x's band: every interval waits for the mechanics' answer
    (here: none comes, so the first interval finds it dead after the deadline)."""
    linked = LinkedCell(load_cell(), reply_timeout_s=0.3)
    master = linked.linked.master
    try:
        rogue = Rogue(linked, ((I64_MIN, I64_MIN + 1), *OPEN[1:]))
        linked.start({"mechanics"})
        linked.step(1)
        assert master.mechanics_waits == 1
        assert not master.image.alive["mechanics"]
        assert isinstance(rogue.receive(1)[0], MechInterval)  # it was sent, then waited for
    finally:
        linked.close()
