"""The PLC's battery-backed memory on disk: `palletizer emulator --state-dir DIR`.

The real FX3U keeps its latched devices (D200-D7999, M500-M7679, S1000-S4095, C100-C199,
C220-C234 and the file registers R; docs/hardware.md#fx3u-devices) across a power cut. The
emulator is a process; when it is killed, the same survives through this store:

- `save()` writes the whole device memory (`DeviceMemory.snapshot()`) atomically: a temporary
  file in the same folder, fsync, rename over the old file, fsync of the folder. A reader never
  sees a torn file: it sees the old one or the new one.
- The file carries a SHA-256 of its content; `load()` checks the format, the version and the
  checksum, and refuses a damaged file with a clear error after moving it aside
  (`latched.json.damaged-N`), so nothing is ever half-loaded and nothing is lost.
- `Cell.restore_latched()` applies it as a power cycle does: latched ranges back, the rest
  cleared, homing required.
- `run()` saves at most every `interval_ms` (wall clock) while the cell runs, and once more
  at a clean stop. After a SIGKILL the file holds what the PLC had at most `interval_ms` plus
  one write before the kill.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import itertools
import json
import os
import threading
import time
from pathlib import Path
from typing import Any, Protocol

from cellspec.errors import PalletizerError

FORMAT = "palletizer-latched-memory"
VERSION = 1
FILE_NAME = "latched.json"
MAX_FILE_BYTES = 4 << 20  # a full memory snapshot is ~0.2 MB
DEFAULT_INTERVAL_MS = 100


class StateStoreError(PalletizerError):
    """The state folder or its file cannot be used."""


class _Memory(Protocol):
    def snapshot(self) -> dict[str, Any]: ...


class _Cell(Protocol):
    @property
    def memory(self) -> _Memory: ...
    @property
    def scans(self) -> int: ...
    def restore_latched(self, memory: dict[str, Any]) -> None: ...


def _digest(body: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


class StateStore:
    """One cell's latched memory in `directory/latched.json`."""

    def __init__(self, directory: Path, *, interval_ms: int = DEFAULT_INTERVAL_MS) -> None:
        if interval_ms <= 0:
            raise StateStoreError(f"state interval {interval_ms} ms must be positive")
        self.directory = directory
        self.path = directory / FILE_NAME
        self.interval_ms = interval_ms
        self.saves = 0
        self._lock = threading.Lock()  # one write at a time, in order
        self._tmp_names = itertools.count()
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StateStoreError(f"{directory}: cannot use as the state folder: {exc}") from exc

    # ---- reading ----
    def load(self) -> dict[str, Any] | None:
        """The saved memory snapshot, None when there is no file yet. A damaged file is moved
        aside and refused (StateStoreError naming both paths)."""
        try:
            with open(self.path, "rb") as f:
                raw = f.read(MAX_FILE_BYTES + 1)
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise StateStoreError(f"{self.path}: cannot read: {exc.strerror}") from exc
        problem = self._problem(raw)
        if problem is None:
            doc = json.loads(raw)
            memory: dict[str, Any] = doc["body"]["memory"]
            return memory
        aside = self._set_aside()
        raise StateStoreError(
            f"{self.path}: {problem}; moved aside to {aside.name}, nothing was loaded "
            "(start again to begin with cleared memory)"
        )

    def _problem(self, raw: bytes) -> str | None:
        if len(raw) > MAX_FILE_BYTES:
            return f"larger than {MAX_FILE_BYTES} bytes"
        try:
            doc = json.loads(raw)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            return f"not a state file (not JSON: {exc})"
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            return f"not a state file (format is not {FORMAT!r})"
        if doc.get("version") != VERSION:
            return f"state file version {doc.get('version')!r}, this emulator reads {VERSION}"
        body = doc.get("body")
        if not isinstance(body, dict) or not isinstance(body.get("memory"), dict):
            return "damaged: no memory in it"
        if doc.get("sha256") != _digest(body):
            return "damaged: its checksum does not match its content"
        return None

    def _set_aside(self) -> Path:
        n = 1
        while (aside := self.path.with_name(f"{FILE_NAME}.damaged-{n}")).exists():
            n += 1
        os.replace(self.path, aside)
        return aside

    # ---- writing ----
    def save(self, memory: dict[str, Any], *, scans: int) -> None:
        """Write atomically (temp file, fsync, rename, fsync of the folder)."""
        body = {"memory": memory, "scans": scans}
        doc = {"format": FORMAT, "version": VERSION, "sha256": _digest(body), "body": body}
        data = json.dumps(doc, sort_keys=True).encode()
        with self._lock:
            tmp = self.path.with_name(f".{FILE_NAME}.tmp-{os.getpid()}-{next(self._tmp_names)}")
            with open(tmp, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
            dir_fd = os.open(self.directory, os.O_RDONLY)
            try:
                os.fsync(dir_fd)
            finally:
                os.close(dir_fd)
            self.saves += 1

    def restore_into(self, cell: _Cell) -> bool:
        """Apply the saved memory to `cell` (a power cycle with the battery kept); False when
        there was none."""
        memory = self.load()
        if memory is None:
            return False
        try:
            cell.restore_latched(memory)
        except PalletizerError as exc:
            aside = self._set_aside()
            raise StateStoreError(
                f"{self.path}: does not fit this cell ({exc}); moved aside to {aside.name}"
            ) from exc
        return True

    async def run(self, cell: _Cell) -> None:
        """Save every `interval_ms` while the cell runs, and once more when cancelled. The
        snapshot is taken between two scans (in the event loop), the write in a thread."""
        try:
            while True:
                t0 = time.monotonic()
                snap = cell.memory.snapshot()
                await asyncio.to_thread(self.save, snap, scans=cell.scans)
                spent = time.monotonic() - t0
                await asyncio.sleep(max(0.0, self.interval_ms / 1000 - spent))
        finally:
            with contextlib.suppress(OSError):
                self.save(cell.memory.snapshot(), scans=cell.scans)
