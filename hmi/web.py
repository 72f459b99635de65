"""The live web view: an HMI page over Modbus TCP, as a real HMI connects to the real PLC.

An aiohttp application that polls the PLC through `PlcClient` (one request per poll: the
contract's D20-D117 block), works out the tool point and the arm's joints from the current
values (the paper's reverse solution, eqs. 10-16), and serves:

    GET  /                  the page (static/web.html: plain HTML, SVG and JavaScript, no build)
    GET  /api/state         the last poll as JSON, the Modbus request log, the job's progress
    POST /api/command/NAME  home, run, stop, reset, estop
    POST /api/fault/NAME    ?axis=A, only where a fault hook was given (an emulator in process)

Nothing here loads the emulator: the same page runs against a real FX3U with the program.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections import deque
from collections.abc import AsyncIterator, Callable
from importlib import resources
from typing import Any

from aiohttp import web

from cellspec.description import CellDescription
from hmi.client import HmiError, PlcClient, PlcStatus
from hmi.job import run_job
from hmi.kinematics import Kinematics
from hmi.links import ModbusLink
from hmi.plan import plan_job
from protocols import contract

POLL_INTERVAL_S = 0.1  # R (ours): 10 polls a second, a typical HMI refresh
LOG_LENGTH = 40
FaultHook = Callable[[str, str | None], None]
COMMANDS = ("home", "run", "stop", "reset", "estop")
_KEY: web.AppKey[WebView] = web.AppKey("view")


class WebView:
    """The state behind the page: one PLC connection, the last poll, the request log."""

    def __init__(
        self,
        desc: CellDescription,
        *,
        plc_host: str,
        plc_port: int,
        faults: dict[str, bool] | None = None,
        fault_hook: FaultHook | None = None,
        boxes: int | None = None,
    ) -> None:
        self.desc = desc
        self.kin = Kinematics.from_cell(desc)
        self.plc_host, self.plc_port = plc_host, plc_port
        self.plc = PlcClient(ModbusLink(host=plc_host, port=plc_port))
        self.faults = faults or {}  # name -> takes an axis
        self.fault_hook = fault_hook
        self.job = plan_job(desc, boxes=boxes)
        self.status: PlcStatus | None = None
        self.error = ""
        self.log: deque[dict[str, Any]] = deque(maxlen=LOG_LENGTH)
        self.activity = "idle"
        self.task: asyncio.Task[Any] | None = None
        self.lock = asyncio.Lock()  # one Modbus request at a time on the connection

    def note(self, what: str, ok: bool = True) -> None:
        self.log.appendleft({"t": round(time.time(), 3), "what": what, "ok": ok})

    async def poll_forever(self) -> None:
        while True:
            try:
                async with self.lock:
                    self.status = await self.plc.status()
                self.error = ""
                self.note(
                    f"FC03 read D{contract.POLL_FIRST}..D"
                    f"{contract.POLL_FIRST + contract.POLL_COUNT - 1}"
                )
            except HmiError as exc:
                self.error = str(exc)
                self.note("FC03 poll failed", ok=False)
            await asyncio.sleep(POLL_INTERVAL_S)

    # ---- state ----
    def state(self) -> dict[str, Any]:
        st = self.status
        out: dict[str, Any] = {
            "connected": st is not None and not self.error,
            "error": self.error,
            "activity": self.activity,
            "log": list(self.log)[:15],
            "faults": self.faults,
            "boxes_planned": len(self.job.boxes),
            "pallet": self._pallet(),
        }
        if st is None:
            return out
        flags = {
            e.name: st.flag(e.name)
            for e in contract.COMMANDS + contract.STATUS
            if e.ref.kind == "M"
        }
        out.update(
            flags=flags,
            alarm_code=st.alarm_code,
            alarms=contract.describe_alarm(st.alarm_code),
            positions_pls=dict(zip(contract.AXES, st.positions_pls, strict=True)),
            boxes_placed=st.boxes_placed,
            arm=self._arm(st.positions_pls),
        )
        return out

    def _arm(self, pls: tuple[int, int, int, int]) -> dict[str, float]:
        """Joints and the tool point for the drawing (eqs. 9-16)."""
        g, k = self.desc.geometry, self.kin
        x, y, z = (float(v) for v in k.pulses_to_distance(pls[0], pls[1], pls[2], check=False))
        theta1, theta2 = pls[2] / k.z_div, pls[1] / k.y_div
        a_rho = pls[0] / k.x_div + g.rx_mm + g.rxy_mm  # the small arm's pivot, radially
        return {
            "x_mm": x,
            "y_mm": y,
            "z_mm": z,
            "theta1_deg": math.degrees(theta1),
            "theta2_deg": math.degrees(theta2),
            "pivot_rho_mm": a_rho,
            "pivot_z_mm": -g.rz_mm,
            "rho_mm": a_rho + g.r_mm * math.cos(theta1),
            "base_x_mm": -g.rxy_mm,
        }

    def _pallet(self) -> list[dict[str, float]]:
        out = []
        for box in self.job.boxes:
            q = box.point("Q").target
            out.append({"x_mm": q.x_mm, "y_mm": q.y_mm, "z_mm": q.z_mm})
        return out

    # ---- commands ----
    async def command(self, name: str) -> None:
        if name in ("home", "run") and self.task is not None and not self.task.done():
            raise HmiError(f"{self.activity} is running: stop it first")
        if name == "home":
            self._start("homing", self._home())
        elif name == "run":
            self._start("running the job", self._run())
        elif name in ("stop", "estop"):
            if self.task is not None:
                self.task.cancel()
            async with self.lock:
                await self.plc.command("cmd_stop" if name == "stop" else "cmd_estop")
            self.note(f"FC05 write {contract.BY_NAME['cmd_' + name].device} (cmd_{name})")
            self.activity = "stopped" if name == "stop" else "e-stop"
        elif name == "reset":
            async with self.lock:
                await self.plc.command("cmd_reset")
            self.note(f"FC05 write {contract.BY_NAME['cmd_reset'].device} (cmd_reset)")

    def _start(self, activity: str, coro: Any) -> None:
        self.activity = activity

        async def wrapped() -> None:
            try:
                await coro
                self.activity = f"{activity}: done"
            except HmiError as exc:
                self.activity = f"{activity}: {exc}"

        self.task = asyncio.create_task(wrapped(), name=activity)

    async def _home(self) -> None:
        async with self.lock:
            await self.plc.command("cmd_home")
        self.note(f"FC05 write {contract.BY_NAME['cmd_home'].device} (cmd_home)")
        while self.status is None or not self.status.homed:
            await asyncio.sleep(POLL_INTERVAL_S)

    async def _run(self) -> None:
        # the job runner talks to the PLC on its own connection (it waits on every move)
        async with PlcClient(ModbusLink(host=self.plc_host, port=self.plc_port)) as plc:
            self.note("job: own connection, FC16 targets + FC05 cmd_move per segment")
            await run_job(plc, self.job)


async def _page(request: web.Request) -> web.Response:
    html = resources.files("hmi").joinpath("static/web.html").read_text("utf-8")
    return web.Response(text=html, content_type="text/html")


async def _state(request: web.Request) -> web.Response:
    return web.json_response(request.app[_KEY].state())


async def _command(request: web.Request) -> web.Response:
    name = request.match_info["name"]
    if name not in COMMANDS:
        return web.json_response(
            {"error": f"no command {name!r} ({', '.join(COMMANDS)})"}, status=404
        )
    try:
        await request.app[_KEY].command(name)
    except HmiError as exc:
        return web.json_response({"error": str(exc)}, status=409)
    return web.json_response({"ok": name})


async def _fault(request: web.Request) -> web.Response:
    view = request.app[_KEY]
    name = request.match_info["name"]
    if view.fault_hook is None or name not in view.faults:
        return web.json_response({"error": f"fault {name!r} is not available here"}, status=404)
    axis = request.query.get("axis")
    try:
        view.fault_hook(name, axis)
    except Exception as exc:  # the hook's own error, shown on the page
        return web.json_response({"error": str(exc)}, status=400)
    view.note(f"fault {name}{' ' + axis if axis else ''} (emulator, not Modbus)")
    return web.json_response({"ok": name})


def make_app(view: WebView) -> web.Application:
    """The aiohttp application; connects to the PLC and polls while it runs."""
    app = web.Application()
    app[_KEY] = view

    async def lifecycle(app: web.Application) -> AsyncIterator[None]:
        async with view.plc:
            poller = asyncio.create_task(view.poll_forever(), name="plc-poll")
            yield
            poller.cancel()
            if view.task is not None:
                view.task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await poller

    app.cleanup_ctx.append(lifecycle)
    app.router.add_get("/", _page)
    app.router.add_get("/api/state", _state)
    app.router.add_post("/api/command/{name}", _command)
    app.router.add_post("/api/fault/{name}", _fault)
    return app
