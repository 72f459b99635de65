"""A dead drive in the compose cabinet: `docker-compose stop drive-y` in the middle of a job.

Run by scripts/docker-demo after the demo (AFTER_DEMO; the compose project is up, its name in
COMPOSE_PROJECT_NAME, the plc's Modbus port in MODBUS_PORT), from the repository root:
    python3 -m tests.docker.dead_drive
What the cabinet shows (docs/services.md, "Clock: lockstep and paced"; the register map): the
y drive's INP and ALM inputs drop (ALM is normally closed: OFF = alarm), RD of the series
chain drops, the program raises its y drive alarm bit (D30 bit 1) and stops the axes; after
`docker-compose start drive-y` (a power-on) a reset and a homing recover the cell. Checked
with pyModbusTCP (a client we did not write); what was seen on stdout as one line,
`dead-drive: result {JSON}`.
Exit 0 when all of that held.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable

from pyModbusTCP.client import ModbusClient

from protocols.contract import INDEX

X_Y_INP, X_Y_ALM, X_RD = 0o16, 0o22, 0o25  # the cell's wiring (docs/cell.md)
X_INPUTS_ADDRESS = 0x3400  # discrete inputs: X from 0x3400 (docs/modbus.md)
Y_DRIVE_ALARM_BIT = 1 << 1
TIMEOUT_S = 300.0  # hang guard only


def log(msg: str) -> None:
    print(f"dead-drive: {msg}", file=sys.stderr, flush=True)


def compose(*args: str) -> None:
    project = os.environ["COMPOSE_PROJECT_NAME"]
    cmd = ["docker-compose", "--project-name", project, "--ansi", "never", *args]
    subprocess.run(cmd, check=True, stdout=sys.stderr, stderr=sys.stderr, timeout=TIMEOUT_S)


def wait(what: str, done: Callable[[], bool]) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while not done():
        if time.monotonic() > deadline:
            raise SystemExit(f"dead-drive: {what}: not within {TIMEOUT_S:g} s")
        time.sleep(0.05)
    log(what)


def main() -> int:
    port = int(os.environ["MODBUS_PORT"])
    plc = ModbusClient(host="127.0.0.1", port=port, timeout=5.0, auto_open=True)

    def m(name: str) -> bool:
        bits = plc.read_coils(INDEX[name], 1)
        return bool(bits and bits[0])

    def x(index: int) -> bool | None:
        bits = plc.read_discrete_inputs(X_INPUTS_ADDRESS + index, 1)
        return None if bits is None else bool(bits[0])

    def alarm_code() -> int:
        words = plc.read_holding_registers(INDEX["alarm_code"], 1)
        return -1 if words is None else int(words[0])

    def positions() -> list[int] | None:
        return plc.read_holding_registers(INDEX["position_x"], 8)

    hmi = [sys.executable, "-m", "palletizer.cli", "hmi", "--port", str(port), "--timeout", "10"]
    job = subprocess.Popen([*hmi, "run", "--boxes", "3", "--pace", "0.1"], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)  # fmt: skip
    seen: dict[str, object] = {}
    try:
        wait("job moving", lambda: m("st_moving"))
        compose("stop", "drive-y")
        wait("y drive alarm bit (D30 bit 1)", lambda: alarm_code() & Y_DRIVE_ALARM_BIT > 0)
        seen["alarm_code"] = alarm_code()
        seen["y_inp"], seen["y_alm"], seen["rd"] = x(X_Y_INP), x(X_Y_ALM), x(X_RD)
        seen["alarm"], seen["servo_ready"] = m("st_alarm"), m("st_servo_ready")
        wait("axes stopped", lambda: not m("st_moving"))
        trail = [positions()]

        def settled() -> bool:  # the pulse outputs ramp down (program: 100 ms of cell time)
            time.sleep(0.5)
            trail.append(positions())
            return trail[-1] == trail[-2]

        wait("positions settled", settled)
        out, err = job.communicate(timeout=TIMEOUT_S)
        seen["job_exit"] = job.returncode
        seen["job_said"] = (err.strip() or out.strip()).splitlines()[-1:]
        compose("start", "drive-y")
        wait("drive y back: RD and y ALM closed", lambda: bool(x(X_RD) and x(X_Y_ALM)))
        reset = subprocess.run([*hmi, "reset"], capture_output=True, text=True, timeout=60)
        seen["reset_exit"] = reset.returncode
        home = subprocess.run([*hmi, "home"], capture_output=True, text=True, timeout=TIMEOUT_S)
        seen["home_exit"] = home.returncode
        seen["homed"], seen["alarm_code_after"] = m("st_homed"), alarm_code()
    finally:
        if job.poll() is None:
            job.kill()
        plc.close()
    print(f"dead-drive: result {json.dumps(seen)}", flush=True)
    ok = (
        seen["y_inp"] is False
        and seen["y_alm"] is False
        and seen["rd"] is False
        and seen["alarm"] is True
        and seen["servo_ready"] is False
        and seen["job_exit"] != 0
        and seen["reset_exit"] == 0
        and seen["home_exit"] == 0
        and seen["homed"] is True
        and seen["alarm_code_after"] == 0
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
