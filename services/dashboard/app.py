"""The dashboard's HTTP and WebSocket routes (Starlette), on top of a :class:`~services.dashboard.bridge.Bridge`.

    GET  /                      the page (static/index.html; static/ holds its scripts and the built three.js)
    WS   /ws                    live: {"type": "hello" | "overview" (1 Hz) | "pose" | "angles" | "event", ...};
                                the browser sends {"watch": "<site>/<person>", "joints": [...]} to choose
    POST /api/calibrate         {"subject", "action"}: one step of the anatomy service's guided calibration
    GET  /api/sessions          ?subject=: the store's recorded sessions of a subject
    GET  /api/session           ?subject=&from=&to=: one session's poses for scrubbing
    GET  /api/export            ?subject=&from=&to=&format=csv|bvh: the session as a file
    GET  /api/exercise          ?subject=&joint=&angle=0&seconds=60&target_min=&target_max=&min_excursion=&invert=
    GET  /healthz               200 "ok"

``authorize(request_or_websocket) -> bool`` is the hook for viewers' credentials (the security issue's access
rules): every route asks it first and answers 403 (WebSocket: close 1008) when it says no. The default lets
everyone in: the server listens on loopback unless told otherwise (config.exposure_warning).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np
from starlette.applications import Starlette
from starlette.background import BackgroundTask
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, PlainTextResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from imocap.bus.keys import BadKey
from imocap.bus.session import BusError, Stopped
from imocap.core import exercise
from imocap.core.pose.clinical import CLINICAL_JOINTS, pose_joint_angles, skeleton_description
from imocap.core.store.export import ExportError
from services.dashboard import history
from services.dashboard.bridge import Bridge, BridgeError, angles_message
from services.dashboard.config import DashboardConfig
from services.dashboard.fanout import ClientQueue, Fanout
from services.dashboard.state import BusState

log = logging.getLogger("imocap.dashboard")

STATIC = Path(__file__).parent / "static"
BACKLOG_S = 60.0  # seconds of curve sent when a browser chooses joints


def _allow_all(_conn) -> bool:
    return True


class Dashboard:
    """The app's state: config, bus state, fan-out and bridge (the bridge opens at startup)."""

    def __init__(self, cfg: DashboardConfig, bridge_factory: Callable[[BusState, Fanout], Bridge]) -> None:
        self.cfg = cfg
        self.state = BusState(int(cfg.keep_s * 60), cfg.live_after_s)
        self.bridge_factory = bridge_factory
        self.fanout: Fanout | None = None
        self.bridge: Bridge | None = None

    async def start(self) -> None:
        """Make the bridge and join the bus in the background: the page is served (saying "bus down") meanwhile."""
        self.fanout = Fanout(asyncio.get_running_loop(), self.cfg.queue_len)
        self.bridge = self.bridge_factory(self.state, self.fanout)
        self._stop = threading.Event()
        self._joiner = threading.Thread(target=self._join_bus, name="dashboard-bus", daemon=True)
        self._joiner.start()

    def _join_bus(self) -> None:
        try:
            self.bridge.open(self._stop)
            log.info("dashboard: on the bus (%s)", ", ".join(self.bridge.bus.connect) or "router")
        except Stopped:
            pass
        except BusError as e:
            log.error("%s", e)

    async def stop(self) -> None:
        self._stop.set()
        await run_in_threadpool(self._joiner.join, 5.0)
        await run_in_threadpool(self.bridge.close)

    def session(self):
        """The Zenoh session, or HistoryUnavailable while the bus is not joined."""
        if self.bridge is None or self.bridge.session is None:
            raise history.HistoryUnavailable("the dashboard is not connected to the bus (is the router running?)")
        return self.bridge.session

    def overview_text(self) -> str:
        self.state.routers = self.bridge.routers() if self.bridge else 0
        view = self.state.overview()
        view["dropped"] = self.fanout.dropped if self.fanout else 0
        return json.dumps(view)

    def angles_since(self, subject: str, joints: tuple[str, ...], n0: int, max_s: float) -> tuple[str | None, int]:
        """The angles message of ``subject``'s poses after the n0-th (at most ``max_s`` of them), and n now."""
        with self.state.lock:
            s = self.state.subjects.get(subject)
            if s is None:
                return None, n0
            t, rv, sig, n = s.poses.since(n0)
        keep = int(max_s * 60)
        if len(t) == 0 or not joints:
            return None, n
        t, rv, sig = t[-keep:], rv[-keep:], sig[-keep:]
        return json.dumps(angles_message(subject, t, rv, sig, joints)), n


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


def make_app(
    cfg: DashboardConfig,
    bridge_factory: Callable[[BusState, Fanout], Bridge],
    authorize: Callable[[object], bool] = _allow_all,
) -> Starlette:
    """The ASGI app. bridge_factory(state, fanout) makes the bus side (``Bridge(bus, state, fanout)``)."""
    dash = Dashboard(cfg, bridge_factory)

    def guarded(handler):
        async def route(request: Request):
            if not authorize(request):
                return _error(403, "not allowed for these credentials")
            try:
                return await handler(request)
            except (BadKey, BridgeError, ExportError, ValueError) as e:
                return _error(400, str(e))
            except history.HistoryUnavailable as e:
                return _error(503, str(e))

        return route

    async def index(_request: Request):
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-cache"})

    async def healthz(_request: Request):
        return PlainTextResponse("ok")

    async def favicon(_request: Request):
        return Response(status_code=204)

    async def calibrate(request: Request):
        body = await request.json()
        dash.session()
        reply = await run_in_threadpool(dash.bridge.calibrate, str(body.get("subject", "")), str(body.get("action")))
        return JSONResponse(reply)

    async def sessions(request: Request):
        subject = request.query_params.get("subject", "")
        return JSONResponse({"sessions": await run_in_threadpool(history.sessions, dash.session(), subject)})

    async def _poses(request: Request):
        q = request.query_params
        lo, hi = (int(q[k]) if q.get(k) else None for k in ("from", "to"))
        return q.get("subject", ""), await run_in_threadpool(
            history.read_poses, dash.session(), q.get("subject", ""), lo, hi
        )

    async def session(request: Request):
        subject, poses = await _poses(request)
        return JSONResponse({"subject": subject, **history.session_frames(poses, cfg.history_max_frames)})

    async def export(request: Request):
        fmt = request.query_params.get("format", "csv")
        if fmt not in history.EXPORT_FORMATS:
            raise ExportError(f"format={fmt!r}: choose csv or bvh")
        subject, poses = await _poses(request)
        path = await run_in_threadpool(history.export, poses, subject, fmt)
        name = f"{subject.replace('/', '_')}-{request.query_params.get('from', 'all')}.{fmt}"
        return FileResponse(path, filename=name, background=BackgroundTask(path.unlink, missing_ok=True))

    async def exercise_view(request: Request):
        return JSONResponse(await run_in_threadpool(_exercise, dash, request.query_params))

    async def ws(websocket: WebSocket):
        if not authorize(websocket):
            await websocket.close(code=1008)
            return
        await websocket.accept()
        client = dash.fanout.add()
        hello = {"type": "hello", "skeleton": skeleton_description(), "joints": list(CLINICAL_JOINTS)}
        await websocket.send_text(json.dumps(hello))
        await websocket.send_text(dash.overview_text())
        tasks = [
            asyncio.create_task(_sender(websocket, client)),
            asyncio.create_task(_overview_loop(dash, client)),
            asyncio.create_task(_angles_loop(dash, client, 1.0 / cfg.angles_hz)),
        ]
        try:
            while True:
                _choose(client, json.loads(await websocket.receive_text()))
        except (WebSocketDisconnect, RuntimeError, ValueError):
            pass
        finally:
            dash.fanout.remove(client)
            for t in tasks:
                t.cancel()

    @contextlib.asynccontextmanager
    async def lifespan(_app):
        await dash.start()
        try:
            yield
        finally:
            await dash.stop()

    routes = [
        Route("/", index),
        Route("/healthz", healthz),
        Route("/favicon.ico", favicon),
        Route("/api/calibrate", guarded(calibrate), methods=["POST"]),
        Route("/api/sessions", guarded(sessions)),
        Route("/api/session", guarded(session)),
        Route("/api/export", guarded(export)),
        Route("/api/exercise", guarded(exercise_view)),
        WebSocketRoute("/ws", ws),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
    app = Starlette(routes=routes, lifespan=lifespan)
    app.state.dashboard = dash
    return app


def _choose(client: ClientQueue, msg: dict) -> None:
    """A browser's choice of subject and joints; the next angles message starts with a backlog."""
    if "watch" in msg:
        client.subject = str(msg["watch"] or "")
    if "joints" in msg:
        client.joints = tuple(j for j in msg["joints"] if j in CLINICAL_JOINTS)[:4]
    client.cursor = None  # send the backlog


async def _sender(websocket: WebSocket, client: ClientQueue) -> None:
    with contextlib.suppress(Exception):
        while True:
            for text in await client.take():
                await websocket.send_text(text)


async def _overview_loop(dash: Dashboard, client: ClientQueue) -> None:
    while True:
        await asyncio.sleep(1.0)
        client.put(dash.overview_text())


async def _angles_loop(dash: Dashboard, client: ClientQueue, period_s: float) -> None:
    client.cursor = None
    while True:
        await asyncio.sleep(period_s)
        if not client.subject:
            continue
        backlog = client.cursor is None
        n0 = 0 if backlog else client.cursor
        text, client.cursor = await run_in_threadpool(
            dash.angles_since, client.subject, client.joints, n0, BACKLOG_S if backlog else 10.0
        )
        if text is not None:
            client.put(text[:-1] + ', "backlog": true}' if backlog else text)


def _exercise(dash: Dashboard, q) -> dict:
    """Repetitions of one clinical angle over the last ``seconds`` of live poses (imocap.core.exercise)."""
    subject, joint = q.get("subject", ""), q.get("joint", "left_knee")
    if joint not in CLINICAL_JOINTS:
        raise ValueError(f"joint={joint!r}: choose one of {', '.join(CLINICAL_JOINTS)}")
    angle = int(q.get("angle", 0))
    seconds = float(q.get("seconds", 60))
    with dash.state.lock:
        s = dash.state.subjects.get(subject)
        if s is None:
            raise ValueError(f"no poses of {subject!r} yet")
        t, rv, _, _ = s.poses.since(max(0, s.poses.n - int(seconds * 60)))
    ca = pose_joint_angles(rv, None, (joint,))
    deg = np.degrees(ca.angles[:, 0, angle])
    params = exercise.RepetitionParams(
        min_excursion_deg=float(q.get("min_excursion", 15)), invert=q.get("invert", "0") in ("1", "true")
    )
    target = None
    if q.get("target_min") not in (None, "") and q.get("target_max") not in (None, ""):
        target = exercise.Target(float(q["target_min"]), float(q["target_max"]))
    reps = exercise.repetitions(t / 1e9, deg, params, target)
    return {
        "subject": subject,
        "joint": joint,
        "angle": ca.names[0][angle],
        "seconds": round(float((t[-1] - t[0]) / 1e9), 1) if len(t) > 1 else 0.0,
        "repetitions": [r.as_dict() for r in reps],
        "summary": exercise.summary(reps),
        "target": None if target is None else {"min_deg": target.min_deg, "max_deg": target.max_deg},
    }
