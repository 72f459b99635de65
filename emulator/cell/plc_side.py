"""The cabinet's PLC half: the FX3U with its program, Y0-Y2 and the FX2N-1PG, one scan at a time.

What crosses the cabinet's wires is the rule of this file: in come the drives' outputs
(OP, INP, ALM, RD), the switches (DOG, limits) and the gripper sensor; out go, per drive, its
input terminals (SON, LSP, LSN, EM2, RES, CR) and its two command lines (PP, NP) over the
interval, and the gripper solenoid. The in-process Cell and the `palletizer plc` service both
call `PlcSide.scan` (the field link carries the same values between processes), so there is
one copy of the PLC-side wiring.
"""

from __future__ import annotations

from typing import Any

from emulator.cell.config import EmulatorConfig
from emulator.mechanics.robot import SwitchStates
from emulator.plc.cpu import FX3UCpu
from emulator.plc.positioning.outputs import PulseOutputs
from emulator.pulse_unit.fx2n_1pg import FX2N1PG
from emulator.signals import LineSignal

_SIGN_ON = LineSignal(0, True)
_SIGN_OFF = LineSignal(0, False)

DriveOutputs = tuple[bool, bool, bool, bool]
"""An MR-J4-A's outputs as wired to the PLC: (OP, INP, ALM, RD); ALM ON = no alarm."""
Terminals = tuple[bool, bool, bool, bool, bool, bool]
"""An MR-J4-A's input terminals: (SON, LSP, LSN, EM2, RES, CR); LSP/LSN/EM2 ON = closed."""
Switches4 = tuple[SwitchStates, SwitchStates, SwitchStates, SwitchStates]
Lines = tuple[LineSignal, LineSignal]  # (PP, NP) of one drive over the interval
FieldCommand = tuple[
    tuple[Terminals, Terminals, Terminals, Terminals],
    tuple[Lines, Lines, Lines, Lines],
    bool,
]
"""What one scan sends the field: terminals and lines per drive (x, y, z, w), the gripper."""

DEAD_DRIVE: DriveOutputs = (False, False, False, False)
"""The outputs of an unpowered drive: no OP, no INP, ALM open (alarm), no RD."""


class PlcSide:
    """The FX3U (program loaded, in RUN), its Y0-Y2 positioning and the FX2N-1PG on unit 0."""

    def __init__(self, emu: EmulatorConfig, program: str, *, program_file: str) -> None:
        self.io = emu.io
        self.scan_period_ns = emu.plc.scan_period_ns
        self.estop_pressed = False
        self.pg = FX2N1PG()
        self.cpu = FX3UCpu(units={0: self.pg})
        self.pulse_outputs = PulseOutputs(self.cpu.memory)
        self.cpu.positioning = self.pulse_outputs
        self.pulse_outputs.init_defaults()
        self.cpu.load_program(program, file=program_file)
        self.cpu.run()
        self._bind()

    def _bind(self) -> None:
        """Precompute index tables for the hot loop (the I/O assignment is fixed per cell)."""
        ins = self.io.inputs
        outs = self.io.outputs
        self._x = self.cpu.memory.x
        self._y = self.cpu.memory.y
        self._y_indices = tuple(
            outs[name].index
            for name in ("servo_on", "drive_reset", "x_clear", "y_clear", "z_clear", "gripper")
        )
        self._x_indices = tuple(
            ins[name].index
            for name in (
                "x_dog", "y_dog", "z_dog", "w_dog", "x_front_limit", "x_rear_limit",
                "y_plus_limit", "y_minus_limit", "z_plus_limit", "z_minus_limit",
                "x_zero", "y_zero", "z_zero", "x_inp", "y_inp", "z_inp", "w_inp",
                "x_alm", "y_alm", "z_alm", "w_alm", "servo_ready", "estop", "gripper_closed",
            )
        )  # fmt: skip
        # per axis x, y, z: the pulse channel (Y000-Y002) feeding it and its sign output
        self._axis_lines = tuple(
            (self.io.channel(a), outs[f"{a}_sign"].index) for a in ("x", "y", "z")
        )
        for a in ("x", "y", "z"):  # each drive's OP is an interrupt input of the FX3U
            self.pulse_outputs.wire_zero_signal(self.io.channel(a), ins[f"{a}_zero"])
        self._input_key: tuple[Any, ...] = ()  # what _terminals were made from
        self._terminals: tuple[Terminals, Terminals, Terminals, Terminals] = ((),) * 4  # type: ignore[assignment]

    def forget_terminals(self) -> None:
        """Work the drives' terminals out afresh at the next scan (after power or restore)."""
        self._input_key = ()

    def scan(
        self,
        now_ns: int,
        outputs: tuple[DriveOutputs, DriveOutputs, DriveOutputs, DriveOutputs],
        switches: Switches4,
        gripper_closed: bool,
    ) -> FieldCommand:
        """One scan at `now_ns` from the field's state at its start; what the field does over
        the next scan period. (Spelled out, with the index tables of _bind unpacked: this
        runs 1000 times per simulated second, and every Python-level operation costs ~10 ns.)"""
        x = self._x
        y = self._y
        sx, sy, sz, sww = switches
        ox, oy, oz, ow = outputs
        # 1. input refresh (indices unpacked from the I/O assignment, see _bind)
        (
            i_xdog, i_ydog, i_zdog, i_wdog, i_xfl, i_xrl, i_ypl, i_yml, i_zpl, i_zml,
            i_xz, i_yz, i_zz, i_xinp, i_yinp, i_zinp, i_winp, i_xalm, i_yalm, i_zalm, i_walm,
            i_rd, i_estop, i_grip,
        ) = self._x_indices  # fmt: skip
        x[i_xdog] = sx.dog
        x[i_ydog] = sy.dog
        x[i_zdog] = sz.dog
        x[i_wdog] = sww.dog
        x[i_xfl] = sx.limit_min
        x[i_xrl] = sx.limit_max
        x[i_ypl] = sy.limit_max
        x[i_yml] = sy.limit_min
        x[i_zpl] = sz.limit_max
        x[i_zml] = sz.limit_min
        x[i_xz], x[i_xinp], x[i_xalm], x_rd = ox  # (OP, INP, ALM, RD)
        x[i_yz], x[i_yinp], x[i_yalm], y_rd = oy
        x[i_zz], x[i_zinp], x[i_zalm], z_rd = oz
        w_op, x[i_winp], x[i_walm], w_rd = ow  # (the wrist's Z goes to the 1PG)
        x[i_rd] = x_rd and y_rd and z_rd and w_rd
        estop = self.estop_pressed
        x[i_estop] = not estop
        x[i_grip] = gripper_closed
        # 2.-3. program, END (communication service), output refresh; the sign outputs as the
        # last END left them, for a pulse output started by this scan's program
        (cx, sgx), (cy, sgy), (cz, sgz) = self._axis_lines
        signs_before = (y[sgx], y[sgy], y[sgz])
        dt = self.scan_period_ns
        self.cpu.scan(now_ns, dt)
        # 4. what goes out to the field for one scan period: the drives' terminals (worked
        # out only on a change), then the pulse lines over the period
        o_son, o_res, o_xc, o_yc, o_zc, o_grip = self._y_indices
        pg = self.pg
        key = (y[o_son], y[o_res], y[o_xc], y[o_yc], y[o_zc], pg.clr, estop, sx, sy, sz, sww)
        if key != self._input_key:
            self._input_key = key
            self._terminals = _terminals(key)
        po = self.pulse_outputs
        started = po.started
        pulses = po.advance(dt)
        fp, rp = pg.advance(dt, dog=sww.dog, pg0=w_op)
        sx_on, sy_on, sz_on = y[sgx], y[sgy], y[sgz]
        if started:  # the start's first pulses left before END, beside the old sign image
            sx_on, sy_on, sz_on = (
                before if started >> ch & 1 else now
                for before, now, ch in zip(
                    signs_before, (sx_on, sy_on, sz_on), (cx, cy, cz), strict=True
                )
            )
        lines = (
            (pulses[cx], _SIGN_ON if sx_on else _SIGN_OFF),
            (pulses[cy], _SIGN_ON if sy_on else _SIGN_OFF),
            (pulses[cz], _SIGN_ON if sz_on else _SIGN_OFF),
            (fp, rp),
        )
        return self._terminals, lines, bool(y[o_grip])

    # ---- power, snapshots ----
    def power_off(self) -> None:
        """The PLC loses its general devices and current values (latched ranges stay); the
        1PG loses its state."""
        self.cpu.power_off()
        self.pulse_outputs.power_off()
        self.pg.power_off()
        self._input_key = ()

    def power_on(self) -> None:
        """The PLC re-initialises its special devices and re-enters RUN."""
        self.cpu.power_on()
        self.pulse_outputs.init_defaults()

    def snapshot(self) -> dict[str, Any]:
        """The PLC half as plain data: the parts of the Cell snapshot it owns."""
        return {
            "estop": self.estop_pressed,
            "cpu": self.cpu.snapshot(),
            "positioning": self.pulse_outputs.snapshot(),
            "pg": self.pg.snapshot(),
        }

    def restore(self, snap: dict[str, Any]) -> None:
        """Back to a snapshot() (the Cell restores atomically around it)."""
        self.estop_pressed = bool(snap["estop"])
        self.cpu.restore(snap["cpu"])
        self.pulse_outputs.restore(snap["positioning"])
        self.pg.restore(snap["pg"])
        self._input_key = ()


def _terminals(key: tuple[Any, ...]) -> tuple[Terminals, Terminals, Terminals, Terminals]:
    """The drives' input terminals from the Y image, the switches and the E-stop: SON,
    LSP/LSN (the limit switches, normally closed), EM2, RES, CR (the clear signal)."""
    son, res, xc, yc, zc, pg_clr, estop, sx, sy, sz, sww = key
    em2 = not estop
    return (
        (bool(son), not sx.limit_max, not sx.limit_min, em2, bool(res), bool(xc)),
        (bool(son), not sy.limit_max, not sy.limit_min, em2, bool(res), bool(yc)),
        (bool(son), not sz.limit_max, not sz.limit_min, em2, bool(res), bool(zc)),
        (bool(son), not sww.limit_max, not sww.limit_min, em2, bool(res), pg_clr),
    )
