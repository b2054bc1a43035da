"""Assembling a running server from its parts (used by `smil serve` and the tests)."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

from app.auth import Guard, origins_for, resolve_token
from app.camera_hub import CameraHub
from app.control_loop import ControlLoop
from app.deploy import deploy_after_training
from app.jobs import JobRunner
from app.remote_jobs import LEASE_S, WorkerJobs
from app.robots import RobotConfig, SimConfig, build_robot
from app.server import AppState, create_app
from app.teleop import Teleop
from storage.datadir import DataDir

log = logging.getLogger(__name__)


@dataclass
class ServeConfig:
    robot: RobotConfig = field(default_factory=SimConfig)  # the backend is its config's
    host: str = "127.0.0.1"
    port: int = 8000
    data: Path = Path("data")
    rate_hz: float = 20.0
    viser: bool = True
    viser_port: int = 0  # loopback; 0: any free port
    max_throttle: float = 1.0
    jobs_run_on: str = "local"  # where a job from the page runs: here, or on a `smil worker`
    worker_lease_s: float = LEASE_S  # a worker this long silent has lost its job
    # this server's name on its local jobs in the catalog; None: host:data folder (a job's
    # files are in its data folder), which a restart on another port keeps. Servers sharing
    # a catalog (PostgreSQL) have their own data folders, so their own names.
    name: str | None = None


def build(config: ServeConfig, token: str | None = None):
    """(FastAPI app, AppState, token). Opening the data folder salvages unfinished files."""
    token = token or resolve_token(config.host)[0]
    data = DataDir(config.data)  # CatalogDamaged: `smil serve` says what to run
    if data.rebuilt is not None:  # the catalog was missing: the checkpoints come back too
        from app.repair import rebuild_checkpoints

        log.warning("the catalog was rebuilt from the files: %d episodes, %d checkpoints",
                    data.rebuilt.episodes, rebuild_checkpoints(data)[0])
    robot = build_robot(config.robot, dt=1.0 / config.rate_hz)
    robot.connect()
    teleop = Teleop(max_throttle=config.max_throttle)
    hub = CameraHub()
    loop = ControlLoop(robot, teleop, hub, data, rate_hz=config.rate_hz)

    def after_job(job) -> None:  # "train and deploy": the checkpoint drives when it is good
        deploy_after_training(data.catalog, data.root, loop, job)

    jobs = JobRunner(data, on_done=after_job, runs_on=config.jobs_run_on,
                     server=config.name)  # None: app.jobs.default_server_name
    state = AppState(robot=robot, data=data, loop=loop, teleop=teleop, hub=hub,
                     guard=Guard(token, origins_for(config.host, config.port)), jobs=jobs,
                     remote=WorkerJobs(jobs, lease_s=config.worker_lease_s))
    if config.viser and robot.world is not None:
        from app.scene import LiveScene

        # loopback only: the browser reaches it through the app (/viser/), behind the token
        state.scene = LiveScene(robot.world, loop, data, "127.0.0.1", config.viser_port)
        state.viser_url = "/viser/"
    return create_app(state), state, token


def page_url(config: ServeConfig, token: str) -> str:
    host = "127.0.0.1" if config.host in ("0.0.0.0", "::") else config.host
    return f"http://{host}:{config.port}/?token={token}"
