"""The FX3U CPU: program loading, RUN/STOP, the scan, power cycle, snapshot.

One scan (FX3U operation cycle): input refresh (the cell has written the X image before
calling `scan`) -> program -> END: special devices, the END services (the Modbus face serves
requests here, as the real PLC does at END), then the Y image is final for the scan and the
cell reads it. Time comes only from the caller's `now_ns`; nothing here reads a clock.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from cellspec.errors import StateError
from emulator.plc.compiler.program import CompiledProgram, ScanFunction, compile_program
from emulator.plc.devices import DeviceMemory
from emulator.plc.il import parse_program
from emulator.plc.ports import PositioningPort, SpecialUnit
from emulator.plc.scan import (
    D_ERROR_NUMBER,
    D_OPERATION_ERROR_CODE,
    D_OPERATION_ERROR_LINE,
    M_ERROR_OCCURRED,
    M_OPERATION_ERROR,
    ScanState,
)
from emulator.plc.specials import (
    clear_at_stop,
    init_special_defaults,
    keep_retentive_timers,
    update_clocks,
)
from emulator.snapshots import restore_atomically

M_RUN, M_RUN_INV, M_FIRST, M_FIRST_INV = 8000, 8001, 8002, 8003  # RUN monitor, initial pulse
D_SCAN_CUR, D_SCAN_MIN, D_SCAN_MAX = 8010, 8011, 8012  # scan time, 0.1 ms units
SCAN_TIME_UNIT_NS = 100_000  # D8010-D8012 count 0.1 ms


class FX3UCpu:
    """An FX3U main unit's CPU over a `DeviceMemory`.

    `units` maps unit numbers (FROM/TO's first operand) to special units; the dict is used by
    reference, so units may be added after construction. `end_services` are called at END of
    every scan, in order, RUN or STOP (the real PLC serves communication in STOP too).
    """

    def __init__(
        self,
        memory: DeviceMemory | None = None,
        *,
        positioning: PositioningPort | None = None,
        units: dict[int, SpecialUnit] | None = None,
    ) -> None:
        self.memory = memory if memory is not None else DeviceMemory()
        self.positioning = positioning
        self.units: dict[int, SpecialUnit] = units if units is not None else {}
        self.end_services: list[Callable[[], None]] = []
        self._state = ScanState()
        self._compiled: CompiledProgram | None = None
        self._scan_fn: ScanFunction | None = None
        self._run_switch = False  # the RUN/STOP switch: survives a power cycle
        self._powered = True
        self._first_scan = False
        self._last_now_ns: int | None = None
        self.scan_count = 0
        init_special_defaults(self.memory)

    # ---- program ----
    def load_program(self, text: str, *, file: str = "<program>") -> None:
        """Parse and compile `text`. Raises ProgramError; a refused program leaves the loaded
        one and the RUN state as they were. Loading in RUN replaces the program from the next
        scan on (like writing during RUN): device memory and timers keep their values, the new
        program's edge memories start cleared.
        """
        compiled = compile_program(parse_program(text, file=file))
        state = ScanState()  # bind() sizes its edge memories (all cleared)
        state.timer_frac_ns[:] = self._state.timer_frac_ns  # timers keep their values
        state.timer_running[:] = self._state.timer_running
        fn = compiled.bind(self.memory, state, self.positioning, self.units)
        self._compiled, self._state, self._scan_fn = compiled, state, fn

    @property
    def program_source(self) -> str | None:
        """The generated Python source of the loaded program (for inspection)."""
        return self._compiled.source if self._compiled is not None else None

    # ---- RUN / STOP ----
    @property
    def running(self) -> bool:
        return self._powered and self._run_switch and self._compiled is not None

    @property
    def powered(self) -> bool:
        return self._powered

    def run(self) -> None:
        """STOP -> RUN. Raises StateError without a valid program or while powered off."""
        if not self._powered:
            raise StateError("the PLC is powered off")
        if self._compiled is None:
            raise StateError("no valid program loaded: the PLC cannot enter RUN")
        if not self._run_switch:
            self._run_switch = True
            self._enter_run()

    def stop(self) -> None:
        """RUN -> STOP: outputs off, general devices cleared unless M8033 (see cpu_specials)."""
        if self._run_switch:
            was_running = self.running
            self._run_switch = False
            if was_running:
                clear_at_stop(self.memory, self._state.timer_frac_ns)
                self._set_run_flags(False)

    def _enter_run(self) -> None:
        mem = self.memory
        self._state.reset()
        self._first_scan = True
        self._last_now_ns = None
        mem.m[M_OPERATION_ERROR] = 0  # the operation error clears at STOP -> RUN
        mem.d[D_OPERATION_ERROR_CODE] = 0
        mem.d[D_OPERATION_ERROR_LINE] = 0
        mem.m[M_ERROR_OCCURRED] = 0
        mem.d[D_ERROR_NUMBER] = 0
        for reg in (D_SCAN_CUR, D_SCAN_MIN, D_SCAN_MAX):
            mem.d[reg] = 0

    def _set_run_flags(self, running: bool) -> None:
        m = self.memory.m
        m[M_RUN] = 1 if running else 0
        m[M_RUN_INV] = 0 if running else 1
        m[M_FIRST] = 1 if running and self._first_scan else 0
        m[M_FIRST_INV] = 1 if running and not self._first_scan else 0

    # ---- the scan ----
    def scan(self, now_ns: int, scan_period_ns: int) -> None:
        """One scan at virtual time `now_ns` (ns), scan period `scan_period_ns` (ns).

        Timers advance by now_ns minus the previous RUN scan's now_ns (0 on the first scan).
        Raises StateError if powered off or if time goes backwards.
        """
        if not self._powered:
            raise StateError("the PLC is powered off: power_on() first")
        if self._last_now_ns is not None and now_ns < self._last_now_ns:
            raise StateError(f"scan time went backwards: {now_ns} < {self._last_now_ns} ns")
        if scan_period_ns <= 0:
            raise StateError(f"scan period must be positive, got {scan_period_ns} ns")
        mem = self.memory
        update_clocks(mem, now_ns)
        fn = self._scan_fn
        if fn is not None and self._run_switch:  # self.running, inlined (powered: checked)
            last = self._last_now_ns
            dt_ns = 0 if last is None else now_ns - last
            self._last_now_ns = now_ns
            m = mem.m
            m[M_RUN] = 1
            m[M_RUN_INV] = 0
            if self._first_scan:
                m[M_FIRST], m[M_FIRST_INV] = 1, 0
                fn(dt_ns)
                self._end_scan_time(scan_period_ns)
                self._first_scan = False
                m[M_FIRST], m[M_FIRST_INV] = 0, 1  # M8002 is ON for the first scan only
            else:
                fn(dt_ns)
                self._end_scan_time(scan_period_ns)
        else:
            self._set_run_flags(False)
        if self.end_services:
            for service in self.end_services:
                service()
        self.scan_count += 1

    def _end_scan_time(self, scan_period_ns: int) -> None:
        d = self.memory.d
        cur = min(scan_period_ns // SCAN_TIME_UNIT_NS, 0xFFFF)
        d[D_SCAN_CUR] = cur
        if self._first_scan:
            d[D_SCAN_MIN] = d[D_SCAN_MAX] = cur
        else:
            if cur < d[D_SCAN_MIN]:
                d[D_SCAN_MIN] = cur
            if cur > d[D_SCAN_MAX]:
                d[D_SCAN_MAX] = cur

    # ---- power ----
    def power_off(self) -> None:
        """Cut power: latched ranges (docs/hardware.md#fx3u-devices, S) and T246-T255 survive, the
        rest clears."""
        if not self._powered:
            return
        with keep_retentive_timers(self.memory):
            self.memory.clear_non_latched()
        self._state.reset()
        self._state.timer_frac_ns[:] = [0] * len(self._state.timer_frac_ns)
        self._powered = False
        self._last_now_ns = None

    def power_on(self) -> None:
        """Restore power: special devices get their defaults; with the RUN switch on and a
        program loaded the CPU enters RUN (first scan again, M8002 ON)."""
        if self._powered:
            return
        self._powered = True
        init_special_defaults(self.memory)
        if self.running:
            self._enter_run()
        else:
            self._set_run_flags(False)

    # ---- snapshot ----
    def snapshot(self) -> dict[str, Any]:
        """Plain data: device memory, scan state, the program text and the CPU's flags."""
        prog = self._compiled.program if self._compiled is not None else None
        return {
            "memory": self.memory.snapshot(),
            "scan_state": self._state.snapshot(),
            "program": None if prog is None else {"text": prog.text, "file": prog.file},
            "run_switch": self._run_switch,
            "powered": self._powered,
            "first_scan": self._first_scan,
            "last_now_ns": self._last_now_ns,
            "scan_count": self.scan_count,
        }

    def restore(self, snap: dict[str, Any]) -> None:
        """Return to a snapshot (reloads its program if it differs from the loaded one). One
        that does not fit raises StateError and leaves the CPU as it was."""
        restore_atomically("PLC restore", self.snapshot, self._restore, snap)

    def _restore(self, snap: dict[str, Any]) -> None:
        prog = snap["program"]
        cur = self._compiled.program if self._compiled is not None else None
        if prog is not None and (
            cur is None or (cur.text, cur.file) != (prog["text"], prog["file"])
        ):
            self.load_program(prog["text"], file=prog["file"])
        elif prog is None:
            self._compiled, self._scan_fn = None, None
            self._state = ScanState()
        self.memory.restore(snap["memory"])
        self._state.restore(snap["scan_state"])
        self._run_switch = bool(snap["run_switch"])
        self._powered = bool(snap["powered"])
        self._first_scan = bool(snap["first_scan"])
        self._last_now_ns = snap["last_now_ns"]
        self.scan_count = int(snap["scan_count"])
