"""The FastAPI app: the page, the HTTP API and the two WebSockets (docs/architecture.md)."""

from __future__ import annotations

import asyncio
import logging
import time
import uuid
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

from fastapi import Depends, FastAPI, HTTPException, Query, Request, WebSocket, WebSocketDisconnect
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from pydantic import Field
from sqlalchemy.exc import DatabaseError

from app.api_models import (
    Estop,
    Health,
    ModeSet,
    RecordingStarted,
    RecordingStopped,
    RobotReset,
    TaskSet,
    TeleopLimits,
)
from app.auth import Guard
from app.camera_hub import CameraHub
from app.control_loop import ControlLoop, ModeError, RecordingError
from app.dart_iterations import IterationExists
from app.dart_noise import DartSettingsError
from app.deploy import DeployError
from app.http_edge import BodyLimit, CatchAll, Name, Seed, StrictBody, validation_error
from app.jobs import JobError, JobRunner, ParamsError
from app.remote_jobs import WorkerJobs
from app.robots.base import Robot
from app.routes import dart, episodes, jobs, meta, policy, viser_proxy, workers
from app.routes.common import check_task, driver_check
from app.status import CameraStatus, RobotStatus, Status, TeleopStatus
from app.takeover import MAX_HOLD_S
from app.teleop import CommandError, NotDriver, Teleop, decode_message, parse_command
from errors import SmilError
from sim.tasks import TASK_INDEX
from storage.catalog import NotFound
from storage.datadir import DataDir, EditError

log = logging.getLogger(__name__)
FRONTEND = Path(__file__).resolve().parent.parent / "frontend"
STATUS_HZ = 10


@dataclass
class AppState:
    robot: Robot
    data: DataDir
    loop: ControlLoop
    teleop: Teleop
    hub: CameraHub
    guard: Guard
    jobs: JobRunner
    remote: WorkerJobs  # the jobs that `smil worker`s run
    viser_url: str | None = None
    scene: object | None = None  # app.scene.LiveScene when viser runs
    started: float = field(default_factory=time.monotonic)


class TaskBody(StrictBody):
    task: Name


class ModeBody(StrictBody):
    mode: Name


class RecordingBody(StrictBody):
    task: Name | None = None


class ResetBody(StrictBody):
    task: Name | None = None
    seed: Seed | None = None


class TeleopSettings(StrictBody):
    """Either or both: the throttle limit, and how long the driver lets go before the policy
    takes back over from a takeover (app/takeover.py)."""

    max_throttle: float | None = Field(default=None, ge=0.0, le=1.0)
    takeover_hold_s: float | None = Field(default=None, ge=0.0, le=MAX_HOLD_S)


class EstopBody(StrictBody):
    engaged: bool


ERROR_CODES: dict[type[Exception], int] = {ModeError: 409, JobError: 409, NotFound: 404,
                                           NotDriver: 409,
                                           IterationExists: 409,
                                           EditError: 422, DartSettingsError: 422,
                                           ParamsError: 422, DeployError: 422,
                                           RecordingError: 507,
                                           SmilError: 422}  # any other of ours: the request's fault


def _json_error(code: int):
    async def handler(_request, e: Exception):
        return JSONResponse({"detail": str(e)}, status_code=code)
    return handler


async def _catalog_error(_request, e: DatabaseError):
    log.error("catalog error: %s", e)
    problem = str(getattr(e, "orig", e)).splitlines()[0]
    return JSONResponse({"detail": f"the catalog cannot be read ({problem}); stop the server "
                                   "and run `smil repair`"}, status_code=503)


def create_app(state: AppState) -> FastAPI:
    @asynccontextmanager
    async def lifespan(_app: FastAPI):
        state.loop.start()
        if state.scene is not None:
            state.scene.start()
        try:
            yield
        finally:
            if state.scene is not None:
                state.scene.stop()
            state.jobs.shutdown()
            state.remote.close()
            state.loop.stop()
            state.robot.disconnect()  # a real robot: wheels, sensor stream and port off

    # the API's own description is behind the token too (routes below)
    app = FastAPI(title="SMIL Studio", lifespan=lifespan, docs_url=None, redoc_url=None,
                  openapi_url=None)
    app.state.smil = state
    auth = Depends(state.guard.require)
    # what changes the robot belongs to the page that drives it (the emergency stop aside)
    may_change = driver_check(state.teleop)
    driver = Depends(may_change)

    for error, code in ERROR_CODES.items():  # our errors, as {"detail"} with their code
        app.add_exception_handler(error, _json_error(code))
    app.add_exception_handler(RequestValidationError, validation_error)
    app.add_exception_handler(DatabaseError, _catalog_error)
    app.add_middleware(BodyLimit, exempt=(("POST", "/api/checkpoints"),  # they bound their own
                                          ("PUT", "/api/workers/checkpoint")))
    app.add_middleware(CatchAll)  # outermost of ours: sees what everything else let through

    @app.get("/openapi.json", dependencies=[auth], include_in_schema=False)
    def openapi():
        return app.openapi()

    @app.get("/docs", dependencies=[auth], include_in_schema=False)
    def docs(request: Request):
        token = state.guard.presented(request.headers, request.query_params)
        return get_swagger_ui_html(openapi_url=f"/openapi.json?token={quote(token or '')}",
                                   title="SMIL Studio API")

    # -- the page ----------------------------------------------------------------------------
    @app.get("/", response_class=HTMLResponse)
    def index(request: Request):
        if not state.guard.valid(state.guard.presented(request.headers, request.query_params)):
            return HTMLResponse("<h1>SMIL Studio</h1><p>Open the URL that <code>smil serve</code> "
                                "printed: it carries the access token.</p>", status_code=401)
        return FileResponse(FRONTEND / "index.html")

    app.mount("/static", StaticFiles(directory=FRONTEND), name="static")

    # -- status and control --------------------------------------------------------------------
    @app.get("/api/health", response_model=Health)
    def health():
        return {"ok": True}

    @app.get("/api/status", dependencies=[auth], response_model=Status)
    def status():
        return status_of(state)

    @app.post("/api/task", dependencies=[auth, driver], response_model=TaskSet)
    def set_task(body: TaskBody):
        check_task(body.task)
        finished = state.loop.set_task(body.task)
        out = {"task": body.task, "index": TASK_INDEX[body.task]}
        if finished is not None:
            rec = state.loop.recording()
            out["finished_episode"] = finished.id
            out["episode_id"] = rec.episode_id if rec else None
        return out

    @app.post("/api/mode", dependencies=[auth, driver], response_model=ModeSet)
    def set_mode(body: ModeBody):
        try:
            state.loop.set_mode(body.mode)
        except ModeError:
            raise
        except ValueError as e:
            raise HTTPException(422, str(e)) from None
        return {"mode": body.mode}

    @app.post("/api/robot/reset", dependencies=[auth, driver], response_model=RobotReset)
    def reset_robot(body: ResetBody):
        if body.task is not None:
            check_task(body.task)
        pose = state.loop.reset_robot(body.task, body.seed)
        return {"pose": list(pose), "task": state.loop.task}

    @app.post("/api/recording/start", dependencies=[auth, driver], response_model=RecordingStarted)
    def start_recording(body: RecordingBody | None = None):
        task = body.task if body else None
        if task is not None:
            check_task(task)
        return {"episode_id": state.loop.start_recording(task)}

    @app.post("/api/recording/stop", dependencies=[auth, driver], response_model=RecordingStopped)
    def stop_recording():
        ep = state.loop.stop_recording("stopped")
        if state.scene is not None:
            state.scene.add_past_episode(ep.id)
        return {"episode_id": ep.id, "frames": ep.frames, "discarded": ep.deleted}

    @app.put("/api/estop", dependencies=[auth], response_model=Estop)
    def put_estop(body: EstopBody):
        """Engaged: the robot stops in every mode and is held until released."""
        state.loop.set_estop(body.engaged)
        return {"engaged": state.loop.estopped}

    @app.get("/api/estop", dependencies=[auth], response_model=Estop)
    def get_estop():
        return {"engaged": state.loop.estopped}

    @app.get("/api/teleop", dependencies=[auth], response_model=TeleopLimits)
    def teleop_settings():
        return _teleop_limits(state)

    @app.put("/api/teleop", dependencies=[auth, driver], response_model=TeleopLimits)
    def put_teleop(body: TeleopSettings):
        if body.max_throttle is not None:
            state.teleop.max_throttle = body.max_throttle
        if body.takeover_hold_s is not None:
            state.loop.takeover.hold_s = body.takeover_hold_s
        return _teleop_limits(state)

    app.include_router(meta.router(state.robot.kind, auth, state.jobs.runs_on, state.jobs.server))
    app.include_router(episodes.router(state.data, auth))
    app.include_router(jobs.router(state.jobs, auth, may_change))
    app.include_router(policy.router(state.jobs, state.loop, auth, driver))
    app.include_router(workers.router(state.remote, auth))
    app.include_router(dart.router(state.loop, state.jobs, auth, driver))
    app.include_router(viser_proxy.router(
        state.guard, lambda: state.scene.server.get_port() if state.scene and state.scene.server else None))

    # -- WebSockets ----------------------------------------------------------------------------
    @app.websocket("/ws/camera")
    async def camera(ws: WebSocket):
        if not await _accept(ws, state.guard):
            return
        viewer = state.hub.add(asyncio.get_running_loop())
        try:
            while True:
                frame = await viewer.next()
                await ws.send_bytes(frame.message())
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            state.hub.remove(viewer)

    @app.websocket("/ws/teleop")
    async def teleop(ws: WebSocket, take_over: bool = Query(False)):
        if not await _accept(ws, state.guard):
            return
        client = uuid.uuid4().hex[:8]
        state.teleop.claim(client, take_over)
        sender = asyncio.create_task(_send_status(ws, state, client))
        try:
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    break
                # the loop executes a command at its next tick (noise and limits applied there)
                await _on_teleop_message(ws, state.teleop, client, message)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            sender.cancel()
            state.teleop.release(client)  # the socket closed: the robot stops

    return app


async def _accept(ws: WebSocket, guard: Guard) -> bool:
    refusal = guard.websocket_refusal(ws)
    if refusal:
        await ws.close(code=1008, reason=refusal)
        return False
    await ws.accept()
    return True


async def _on_teleop_message(ws: WebSocket, teleop: Teleop, client: str, message: dict):
    """Handle one client message (an ASGI websocket.receive); the accepted command, or
    None. Anything else is refused with an error message, and the socket stays open."""
    text = message.get("text")
    try:
        if text is None:
            raise CommandError("binary messages are not commands: send text JSON")
        msg = decode_message(text)
        if isinstance(msg, dict) and msg.get("take_over") is True and len(msg) == 1:
            teleop.claim(client, take_over=True)
            return None
        action = parse_command(msg)
    except CommandError as e:
        teleop.refuse()
        await ws.send_json({"type": "error", "detail": str(e)})
        return None
    if not teleop.submit(client, action):
        await ws.send_json({"type": "error", "detail": "another client is driving; send "
                                                       "{\"take_over\": true} to take over"})
        return None
    return action


def _teleop_limits(state: AppState) -> TeleopLimits:
    return TeleopLimits(max_throttle=state.teleop.max_throttle,
                        takeover_hold_s=state.loop.takeover.hold_s)


async def _send_status(ws: WebSocket, state: AppState, client: str) -> None:
    try:
        while True:
            message = status_of(state).model_dump(mode="json")
            message |= {"type": "status", "you_drive": state.teleop.driver() == client,
                        "client_id": client}  # the page names itself with it (X-Smil-Client)
            await ws.send_json(message)
            await asyncio.sleep(1 / STATUS_HZ)
    except (WebSocketDisconnect, RuntimeError, asyncio.CancelledError):
        pass


def status_of(state: AppState) -> Status:
    robot, snap = state.robot, state.loop.snapshot()
    return Status(
        robot=RobotStatus(kind=robot.kind, map=robot.map_name, pose=robot.pose(),
                          environment=robot.environment(), collisions=robot.collisions,
                          details=robot.details()),
        **dict(snap),
        storage=state.data.storage(), driver=state.teleop.driver() is not None,
        teleop=TeleopStatus(max_throttle=state.teleop.max_throttle, refused=state.teleop.refused,
                            accepted=state.teleop.accepted,
                            takeover_hold_s=state.loop.takeover.hold_s),
        jobs=state.jobs.running(),
        camera=CameraStatus(viewers=state.hub.viewers, published=state.hub.published,
                            stale_frames=snap.stale_frames),
        viser_url=state.viser_url)
