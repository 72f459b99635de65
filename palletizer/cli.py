"""`palletizer`: the command line. One function per subcommand, registered in `SUBCOMMANDS`.

    palletizer plan [--config FILE] [--boxes N] [--json] [--plot FILE.png]
    palletizer emulator [--config FILE] [--host H] [--port P] [--unit N] [--speed FACTOR|max]
    palletizer hmi home|teach|move|grip|release|run|status|reset [--host H] [--port P] ...
    palletizer demo [--boxes N] [--speed FACTOR|max] [--json] [--program palletizer|plc-kinematics]
    palletizer fault [--broker HOST:PORT] drive|switch|encoder|power|estop|pulse ...

    palletizer scenario FILE... [--junit OUT.xml] [--trace OUT.vcd]
    palletizer trace --signals A,B,... --vcd FILE [--job [--boxes N] | --scenario FILE]
    palletizer web [--port 8080] [--plc-host H --plc-port P | --emulator [--speed F]]

Every command that reads a cell description takes `--config FILE` (only the keys to change,
layered over the shipped defaults) and `--print-config` (print the merged result as TOML).

To add a subcommand: write ``_add_<name>(sub)`` (declares its arguments and sets
``func=_run_<name>``) and ``_run_<name>(args) -> int``, and add the adder to `SUBCOMMANDS`.
Project errors (bad config, unreachable point) print one clear line and exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from cellspec.errors import PalletizerError
from cellspec.loader import load_cell, to_toml
from hmi.plan import job_to_dict, job_to_text, plan_job
from palletizer import fault_cmd, hmi_cmd, serve, services, web_cmd
from palletizer.args import add_config_options, add_print_config, boxes, speed_factor
from palletizer.demo import demo_main
from palletizer.hil import scenario_cmd, trace_cmd


def _add_plan(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "plan",
        help="plan a palletizing job: points, pulses, linked moves",
        description="Print the job: per box the six points in distance (mm) and pulse "
        "coordinates, per segment the axis moves and frequencies (eqs. 17-18).",
    )
    add_config_options(p)
    p.add_argument("--boxes", type=boxes, default=None,
                   help="plan boxes 1..N (default: the whole pallet pattern)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the job as JSON")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE.png",
                   help="also draw the planned path (side and top view) into FILE.png")  # fmt: skip
    p.set_defaults(func=_run_plan)


def _run_plan(args: argparse.Namespace) -> int:
    job = plan_job(load_cell(args.config), boxes=args.boxes)
    if args.json:
        json.dump(job_to_dict(job), sys.stdout, indent=1, ensure_ascii=False)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(job_to_text(job))
    if args.plot is not None:
        from hmi.plot import plot_job  # matplotlib: loaded only when a plot is asked for

        plot_job(job, args.plot)
        print(f"plot written to {args.plot}", file=sys.stderr)
    return 0


@dataclass(frozen=True, slots=True)
class _Delegated:
    """A subcommand whose arguments and body live in another module of palletizer/."""

    name: str
    module: ModuleType  # has add_arguments(parser) and the `run` function
    run: str
    help: str
    description: str
    adder: str = "add_arguments"  # the module's function that declares the arguments

    def add(self, sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
        p = sub.add_parser(self.name, help=self.help, description=self.description)
        getattr(self.module, self.adder)(p)
        if (
            "--config" in p._option_string_actions
            and "--print-config" not in p._option_string_actions
        ):
            add_print_config(p)  # every command that reads a cell description can show it
        p.set_defaults(func=self)

    def __call__(self, args: argparse.Namespace) -> int:
        result: int = getattr(self.module, self.run)(args)
        return result


_EMULATOR = _Delegated(
    "emulator",
    serve,
    "run_emulator",
    help="run the virtual cell, serving Modbus TCP",
    description="Run the virtual cell (FX3U + FX2N-1PG + 4 MR-J4-A + robot) paced at "
    "FACTOR × real time, serving the PLC's devices over Modbus TCP until Ctrl-C.",
)
_HMI = _Delegated(
    "hmi",
    hmi_cmd,
    "run_operation",
    help="operate a PLC over Modbus TCP: home, teach, move, run a job, status, reset",
    description="The HMI: drives the palletizer program through the register contract "
    "(docs/register-map.md) over Modbus TCP; works against a real FX3U with that program.",
)
_SCENARIO = _Delegated(
    "scenario",
    scenario_cmd,
    "run_scenarios",
    help="run timed scenario files (stimuli, faults, expectations) in virtual time",
    description="Run scenario TOML files deterministically in virtual time; report each "
    "expectation with the time it was met; exit 1 if one failed (docs/testing.md).",
)
_TRACE = _Delegated(
    "trace",
    trace_cmd,
    "run_trace",
    help="record signals of a job or a scenario as VCD / CSV / PNG",
    description="Record the named signals of the virtual cell, once per scan, while it runs "
    "a pallet job or a scenario; write VCD (GTKWave), CSV or a plot (docs/testing.md).",
)
_WEB = _Delegated(
    "web",
    web_cmd,
    "run_web",
    help="the live web view: an HMI page over Modbus (home, run, stop, reset, e-stop)",
    description="Serve the live web view of the cell on HTTP: robot side and top views, "
    "the pallet, axis positions and speeds, flags, alarms, the Modbus request log.",
)

_FAULT = _Delegated(
    "fault",
    fault_cmd,
    "run_fault",
    help="inject a fault into a running cell over MQTT (needs --allow-faults there)",
    description="Publish a fault command (docs/services.md, fault injection) to a cell "
    "started with --mqtt and --allow-faults, and print its answer.",
)

# The cell as one service per device, wired by the field link (palletizer/services.py).
_SERVICE_HELP = (
    ("plc", "the PLC service: FX3U + program + FX2N-1PG, Modbus TCP, field link master",
     "The FX3U with its program and the FX2N-1PG, serving Modbus TCP, clock master of the "
     "field link (docs/services.md); the drives and the mechanics join it."),
    ("drive", "one MR-J4-A drive service on the field link",
     "One MR-J4-A (parameters from the cell file) joining the PLC service's field link."),
    ("mechanics", "the robot mechanics service on the field link: switches, gripper",
     "The robot (lead screw, reducers, DOG and limit switches, gripper) joining the PLC "
     "service's field link."),
    ("health", "ask a service's health probe; exit 0 when it is up",
     "Connect to a service's --health-port, print its status line; exit 0 if it says ok."),
)  # fmt: skip
_SERVICES = tuple(
    _Delegated(name, services, f"run_{name}", h, d, f"add_{name}_arguments")
    for name, h, d in _SERVICE_HELP
)


def _add_demo(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "demo",
        help="cell + HMI in one process over loopback Modbus TCP: home and palletize",
        description="Start the cell and the HMI in one process, connected over a real "
        "loopback Modbus TCP socket; home, palletize, and print the summary.",
    )
    p.add_argument("--boxes", type=boxes, default=None,
                   help="boxes 1..N (default: the whole pallet, 27)")  # fmt: skip
    p.add_argument("--speed", type=speed_factor, default=None, metavar="FACTOR|max",
                   help="virtual time per wall time, e.g. 1 (real time) or 10; 'max' (also "
                   "spelled 'free', the default) runs as fast as this machine allows")  # fmt: skip
    add_config_options(p)
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--program", choices=("palletizer", "plc-kinematics"), default="palletizer",
                   help="plc-kinematics: the PLC computes points and frequencies")  # fmt: skip
    p.set_defaults(func=_run_demo)


def _run_demo(args: argparse.Namespace) -> int:
    config = str(args.config) if args.config is not None else None
    return demo_main(
        boxes=args.boxes, speed=args.speed, as_json=args.json, config=config, program=args.program
    )


SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction[argparse.ArgumentParser]], None], ...] = (
    _add_plan,
    _EMULATOR.add,
    _HMI.add,
    _add_demo,
    _FAULT.add,
    _SCENARIO.add,
    _TRACE.add,
    _WEB.add,
    *(s.add for s in _SERVICES),
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="palletizer", description="Virtual palletizing cell and its HMI."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in SUBCOMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 2 usage or project error)."""
    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        if getattr(args, "print_config", False):
            desc = load_cell(args.config)
            if args.command in ("emulator", "demo"):  # they build a cell: check its sections too
                from emulator.cell.config import emulator_config

                emulator_config(desc)
            sys.stdout.write(to_toml(desc.document))
            return 0
        return func(args)
    except PalletizerError as exc:
        print(f"palletizer {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"palletizer {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C outside a command's own handling (e.g. while starting)
        print(f"palletizer {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
