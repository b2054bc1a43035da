"""Long jobs (training, evaluation, DART estimation) as their own processes.

A job is a `smil` command line run with a lower CPU priority: the server's control loop and
page keep their timing while it trains, and a crash of the job cannot take the server down.
Each job has a folder `data/jobs/<id>/` with `log.txt` (its stderr), `stdout.json` (its
`--json` output) and `events.jsonl` (the trainer's events, tailed for the live curves).
One job runs at a time (a 2-core laptop cannot train twice at once); later ones queue.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from app.checkpoints import checkpoint_path, new_id, register_checkpoint
from app.http_edge import Seed
from app.parent_watch import runner_env
from errors import SmilError
from sim.tasks import TASKS, check_task_names
from storage.datadir import DataDir
from storage.models import Checkpoint, Job
from storage.schema import MAX_DART_ITERATION
from storage.training_view import Selection, selection_summary
from trainer.config import MAX_MEMBERS

log = logging.getLogger(__name__)
FINAL = ("done", "failed", "cancelled", "interrupted")
NICENESS = 10
JOB_ENV = "SMIL_JOB_ID"  # set in every job's environment: how a restarted server knows its own
CANCEL_GRACE_S = 10.0
RUNS_ON = ("local", "worker")  # this server's own runner, or a `smil worker` elsewhere


class JobError(SmilError, ValueError):
    """A job that cannot be started or changed as asked (HTTP 409/422)."""


@dataclass(frozen=True)
class JobPaths:
    dir: Path

    @property
    def log(self) -> Path:
        return self.dir / "log.txt"

    @property
    def stdout(self) -> Path:
        return self.dir / "stdout.json"

    @property
    def events(self) -> Path:
        return self.dir / "events.jsonl"


# -- what each kind of job takes and does ------------------------------------------------------
Iterations = Annotated[list[Annotated[int, Field(ge=0, le=MAX_DART_ITERATION)]],
                       Field(max_length=1000)]
MAP_NAME = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"  # a name, never a path
_FLOOR = r"(?:[A-Za-z0-9][A-Za-z0-9_.-]{0,63}|generated:\d{1,6}(?:-\d{1,6})?)"
FLOOR_SPEC = rf"^{_FLOOR}(?:\s*,\s*{_FLOOR})*$"  # names and generated:A-B, never paths
MAX_EVAL_FLOORS = 20  # a generated floor takes seconds to make


class ParamsError(SmilError, ValueError):
    """Parameters that pass their types but name nothing that exists (HTTP 422)."""


class Params(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class TrainParams(Params):
    variant: str = "smil"
    preset: str = "cpu-quick"
    epochs: int | None = Field(default=None, ge=1, le=1000)
    max_steps: int | None = Field(default=None, ge=1, le=10_000_000)
    tasks: list[str] | None = Field(default=None, max_length=len(TASKS))
    dart_iterations: Iterations | None = None
    maps: list[Annotated[str, Field(pattern=MAP_NAME)]] | None = Field(default=None, max_length=1000)
    seed: Seed | None = None
    # the person's corrections of a deployed policy (smil train --no-corrections, ...)
    corrections: bool = True
    correction_window: int = Field(default=0, ge=0, le=200)
    correction_weight: float = Field(default=1.0, gt=0.0, le=100.0)
    deploy: bool = False  # "train and deploy": deploy the checkpoint when the job ends well
    nproc: int = Field(default=1, ge=1, le=64)  # processes (one per GPU): smil train --nproc
    members: int = Field(default=1, ge=1, le=MAX_MEMBERS)  # an ensemble: smil train --members
    backbone: str | None = None  # smil train --backbone; None: the preset's
    input_size: tuple[int, int] | None = None  # (width, height): smil train --input-size; None: the preset's
    steer_weight: float | None = Field(default=None, gt=0.0)  # smil train --steer-weight; None: 1
    # smil train --flip-tasks: the tasks whose images are mirrored; None: the traverse tasks
    flip_tasks: list[str] | None = Field(default=None, max_length=len(TASKS))
    ema: float = Field(default=0.0, ge=0.0, lt=1.0)  # smil train --ema; 0: the last step's weights

    @field_validator("variant", "preset")
    @classmethod
    def _known(cls, v: str, info: ValidationInfo) -> str:
        from trainer.config import PRESETS, VARIANTS

        known = {"variant": VARIANTS, "preset": PRESETS}[info.field_name]
        if v not in known:
            raise ValueError(f"unknown {info.field_name} {v!r}; expected one of {', '.join(known)}")
        return v

    @field_validator("backbone")
    @classmethod
    def _backbone(cls, v: str | None) -> str | None:
        from trainer.config import check_backbone

        if v is not None:
            check_backbone(v)  # its ConfigError is a ValueError: a 422 that names the choices
        return v

    @field_validator("input_size")
    @classmethod
    def _input_size(cls, v: tuple[int, int] | None) -> tuple[int, int] | None:
        from trainer.config import check_input_size

        if v is not None:
            check_input_size(v)
        return v

    @field_validator("tasks", "flip_tasks")
    @classmethod
    def _task_names(cls, v: list[str] | None, info: ValidationInfo) -> list[str] | None:
        if v == [] and info.field_name == "tasks":
            raise ValueError(f"tasks names no task; expected some of {', '.join(TASKS)}")
        if v is not None:
            check_task_names(v, info.field_name)
        return v

    @model_validator(mode="after")
    def _a_config_the_trainer_takes(self) -> TrainParams:
        from trainer.config import make_config

        make_config(self.variant, self.preset, steer_weight=self.steer_weight)  # its bounds
        return self

    @model_validator(mode="after")
    def _one_process_for_an_ensemble(self) -> TrainParams:
        if self.members > 1 and self.nproc > 1:
            raise ValueError("an ensemble's networks train one after another in one process: "
                             "members > 1 needs nproc 1")
        return self


class EvalParams(Params):
    checkpoint_id: str = Field(max_length=200)
    # the test floors (never trained on): map names and generated:A-B, by commas
    map: str = Field(default="floor1", pattern=FLOOR_SPEC, max_length=500)
    trials: int = Field(default=10, ge=1, le=500)
    seed: Seed = 0


class DartEstimateParams(Params):
    checkpoint_id: str = Field(max_length=200)
    alpha: float = Field(default=2.0, ge=0.0, le=1000.0)
    dart_iterations: Iterations | None = None


def map_for_job(name: str, data: DataDir) -> str:
    """What a job from the API may drive on: a built-in map, or a map file the user put in
    the data folder's `maps/`, by name. Never a path the client chose."""
    from sim.mapfile import MAPS_DIR

    for folder in (data.root / "maps", MAPS_DIR):
        path = folder / f"{name}.json"
        if path.is_file():
            return str(path)
    known = sorted({p.stem for d in (data.root / "maps", MAPS_DIR) for p in d.glob("*.json")})
    raise ParamsError(f"unknown map {name!r}; maps: {', '.join(known)} (put a map file in "
                      f"{data.root / 'maps'} to add one)")


def floors_for_job(spec: str, data: DataDir) -> str:
    """A SPEC from the API as the eval command takes it: each name resolved by map_for_job,
    generated floors kept as they are (made in the data folder's maps/)."""
    from sim.floors import parse_floor_spec

    entries = [e.strip() for e in spec.split(",") if e.strip()]
    try:
        count = len(parse_floor_spec(spec))
    except ValueError as e:
        raise ParamsError(str(e)) from None
    if count > MAX_EVAL_FLOORS:
        raise ParamsError(f"{count} floors: an evaluation from the page takes at most "
                          f"{MAX_EVAL_FLOORS} (smil eval --floors takes any number)")
    return ",".join(e if e.startswith("generated:") else map_for_job(e, data) for e in entries)


def train_selection(p: TrainParams) -> Selection:
    return Selection(tasks=tuple(p.tasks) if p.tasks else None,
                     dart_iterations=tuple(p.dart_iterations) if p.dart_iterations else None,
                     maps=tuple(p.maps) if p.maps else None, corrections=p.corrections,
                     correction_window=p.correction_window)


def selection_for_form(p: TrainParams, data: DataDir) -> dict:
    """What training with these parameters would use (the form shows it), split as the
    training will split it."""
    from trainer.config import make_config

    cfg = make_config(p.variant, p.preset, seed=p.seed)
    return selection_summary(data, train_selection(p), cfg.val_fraction, cfg.seed)


def check_training_selection(p: TrainParams, data: DataDir) -> None:
    summary = selection_for_form(p, data)
    if not any(part["train"] for part in summary["split"].values()):
        raise ParamsError("nothing to train on: no training frames in the selected episodes "
                          "(record episodes of the selected tasks, or select others)")


class TrainJob:
    Params = TrainParams

    def argv(self, p: TrainParams, paths: JobPaths, runner: JobRunner) -> list[str]:
        check_training_selection(p, runner.data)  # refused now, not after the job started
        out = runner.checkpoint_path(paths.dir.name)
        argv = ["train", "--data", str(runner.data.root), "--variant", p.variant, "--preset",
                p.preset, "--events", str(paths.events), "--out", str(out)]
        for flag, value in (("--epochs", p.epochs), ("--max-steps", p.max_steps),
                            ("--seed", p.seed), ("--nproc", p.nproc if p.nproc > 1 else None),
                            ("--members", p.members if p.members > 1 else None),
                            ("--backbone", p.backbone), ("--steer-weight", p.steer_weight),
                            ("--ema", p.ema or None),
                            ("--input-size", p.input_size and f"{p.input_size[0]}x{p.input_size[1]}"),
                            ("--correction-window", p.correction_window or None),
                            ("--correction-weight",
                             None if p.correction_weight == 1 else p.correction_weight)):
            if value is not None:
                argv += [flag, str(value)]
        if p.tasks:
            argv += ["--tasks", ",".join(p.tasks)]
        if p.dart_iterations:
            argv += ["--dart-iterations", ",".join(map(str, p.dart_iterations))]
        if p.flip_tasks is not None:
            argv += ["--flip-tasks", ",".join(p.flip_tasks) or "none"]
        if p.maps:  # names the episodes carry: nothing is loaded from them
            argv += ["--maps", ",".join(p.maps)]
        if not p.corrections:
            argv.append("--no-corrections")
        return argv

    def finish(self, job: Job, p: TrainParams, paths: JobPaths, runner: JobRunner) -> dict:
        ckpt = runner.register_checkpoint(runner.checkpoint_path(job.id), source="trained",
                                          checkpoint_id=job.id)
        job.checkpoint_id = ckpt.id
        return {"checkpoint_id": ckpt.id, "metrics": ckpt.metrics}


class EvalJob:
    Params = EvalParams

    def argv(self, p: EvalParams, paths: JobPaths, runner: JobRunner) -> list[str]:
        ckpt = runner.data.catalog.checkpoint(p.checkpoint_id)
        return ["eval", "--checkpoint", str(runner.data.root / ckpt.path), "--floors",
                floors_for_job(p.map, runner.data), "--data", str(runner.data.root),
                "--trials", str(p.trials), "--seed", str(p.seed), "--json",
                "--events", str(paths.events)]

    def finish(self, job: Job, p: EvalParams, paths: JobPaths, runner: JobRunner) -> dict:
        job.checkpoint_id = p.checkpoint_id
        return json.loads(paths.stdout.read_text())


class DartEstimateJob:
    Params = DartEstimateParams

    def argv(self, p: DartEstimateParams, paths: JobPaths, runner: JobRunner) -> list[str]:
        ckpt = runner.data.catalog.checkpoint(p.checkpoint_id)
        argv = ["dart-estimate", "--data", str(runner.data.root), "--checkpoint",
                str(runner.data.root / ckpt.path), "--alpha", str(p.alpha), "--json"]
        if p.dart_iterations:
            argv += ["--dart-iterations", ",".join(map(str, p.dart_iterations))]
        return argv

    def finish(self, job: Job, p: DartEstimateParams, paths: JobPaths,
               runner: JobRunner) -> dict:
        job.checkpoint_id = p.checkpoint_id
        return json.loads(paths.stdout.read_text())


JOB_KINDS = {"train": TrainJob(), "eval": EvalJob(), "dart_estimate": DartEstimateJob()}


# -- running them -----------------------------------------------------------------------------
def default_server_name(data: DataDir) -> str:
    """host:data folder: stable across restarts (on another port too), and two servers on
    one machine with their own data folders and one shared catalog differ."""
    return f"{socket.gethostname()}:{data.root.resolve()}"


class JobRunner:
    def __init__(self, data: DataDir, on_done: Callable[[Job], None] | None = None,
                 command: list[str] | None = None, runs_on: str = "local",
                 server: str | None = None):
        self.data = data
        self.runs_on = runs_on  # where a job runs unless its request says
        # this runner's name on its local jobs: servers sharing a catalog tell theirs apart
        self.server = server or default_server_name(data)
        self.on_done = on_done  # called from the watcher thread when a job ends well, before
        # it is stored as done: it may add to the job's result
        self.command = command or [sys.executable, "-m", "app.cli"]
        self.jobs_dir = data.root / "jobs"
        self.checkpoints_dir = data.root / "checkpoints"
        self.jobs_dir.mkdir(parents=True, exist_ok=True)
        self.checkpoints_dir.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._running: dict[str, subprocess.Popen] = {}
        self._cancelling: set[str] = set()
        self._queue: list[str] = []
        self._interrupt_leftovers()

    def paths(self, job_id: str) -> JobPaths:
        return JobPaths(self.jobs_dir / job_id)

    def checkpoint_path(self, checkpoint_id: str) -> Path:
        return checkpoint_path(self.data, checkpoint_id)

    def _owns(self, job: Job) -> bool:
        """A local job of this server's (one from before jobs were named: the one server's)."""
        return job.runs_on == "local" and job.server in (self.server, None)

    def _interrupt_leftovers(self) -> None:
        """Jobs a previous run of this server left running or queued are not watched by
        anyone now. Another server's local jobs are that server's, even in a shared catalog;
        a worker's jobs are the worker's: its heartbeat decides (app.remote_jobs)."""
        for job in self.data.catalog.jobs():
            if job.status not in FINAL and self._owns(job):
                if job.pid and job.status == "running" and _is_job_process(job.pid, job.id):
                    _terminate_group(job.pid, signal.SIGTERM)  # orphaned by a crashed server
                job.status, job.error = "interrupted", "the server stopped while it ran"
                job.finished_at = _now()
                self.data.catalog.put(job)

    # -- submit, cancel ---------------------------------------------------------------------
    def submit(self, kind: str, params: dict, runs_on: str | None = None) -> Job:
        """Queue a job. runs_on "local" (the default unless the server says otherwise): this
        runner starts it; "worker": it waits for a `smil worker` to claim it (app.remote_jobs)."""
        if kind not in JOB_KINDS:
            raise JobError(f"unknown job kind {kind!r}; expected one of {', '.join(JOB_KINDS)}")
        runs_on = runs_on or self.runs_on
        if runs_on not in RUNS_ON:
            raise JobError(f"unknown place to run {runs_on!r}; expected one of {', '.join(RUNS_ON)}")
        spec = JOB_KINDS[kind]
        p = spec.Params(**params)  # pydantic's ValidationError: a 422 with the field
        job_id = new_id(kind)
        paths = self.paths(job_id)
        argv = spec.argv(p, paths, self)  # refuses now what could not run: checked here either way
        paths.dir.mkdir(parents=True)
        (paths.dir / "argv.json").write_text(json.dumps(argv))
        job = Job(id=job_id, kind=kind, params=p.model_dump(), status="queued", runs_on=runs_on,
                  server=self.server if runs_on == "local" else None,
                  log_path=str(paths.log.relative_to(self.data.root)))
        self.data.catalog.put(job)
        if runs_on == "local":
            with self._lock:
                self._queue.append(job_id)
            self._start_next()
        return self.data.catalog.job(job_id)

    def cancel(self, job_id: str) -> Job:
        job = self.data.catalog.job(job_id)
        if job.status in FINAL:
            raise JobError(f"job {job_id} has already ended ({job.status})")
        if job.runs_on == "worker":
            return self._cancel_on_worker(job)
        if not self._owns(job):
            raise JobError(f"job {job_id} runs on server {job.server}: cancel it from that "
                           "server's page")
        with self._lock:
            if job_id in self._queue:
                self._queue.remove(job_id)
                job.status, job.finished_at = "cancelled", _now()
                self.data.catalog.put(job)
                return job
            proc = self._running.get(job_id)
            self._cancelling.add(job_id)
        if proc is not None:
            _terminate_group(proc.pid, signal.SIGTERM)  # the trainer stops at the next step
            threading.Timer(CANCEL_GRACE_S, lambda: proc.poll() is None and
                            _terminate_group(proc.pid, signal.SIGKILL)).start()
        return self.data.catalog.job(job_id)

    def _cancel_on_worker(self, job: Job) -> Job:
        """Queued: cancelled now (unless a worker claims it this instant). Running: the
        worker sees the request in its next report's answer and stops the job."""
        catalog = self.data.catalog
        if not catalog.update_job_if(job.id, "queued", status="cancelled", finished_at=_now()):
            catalog.update_job_if(job.id, "running", cancel_requested=True)
        return catalog.job(job.id)

    def shutdown(self) -> None:
        """The server stops: stop its jobs too (nobody would watch them). A worker's job
        goes on: the worker reports to the server when it is back."""
        with self._lock:
            self._queue.clear()
            running = list(self._running.items())
        for job_id, proc in running:
            self._cancelling.add(job_id)
            _terminate_group(proc.pid, signal.SIGTERM)
        for _, proc in running:
            try:
                proc.wait(timeout=CANCEL_GRACE_S)
            except subprocess.TimeoutExpired:
                _terminate_group(proc.pid, signal.SIGKILL)

    def running(self) -> list[str]:
        with self._lock:
            return list(self._running)

    # -- the process ------------------------------------------------------------------------
    def _start_next(self) -> None:
        with self._lock:
            if self._running or not self._queue:
                return
            job_id = self._queue.pop(0)
            paths = self.paths(job_id)
            argv = json.loads((paths.dir / "argv.json").read_text())
            try:
                with open(paths.log, "ab") as err, open(paths.stdout, "wb") as out:
                    proc = subprocess.Popen(self.command + argv, stdout=out, stderr=err,
                                            stdin=subprocess.DEVNULL, start_new_session=True,
                                            env=os.environ | runner_env() | {
                                                              "PYTHONUNBUFFERED": "1",
                                                              JOB_ENV: job_id,
                                                              # the server's own catalog, wherever
                                                              "SMIL_DATABASE_URL": self.data.catalog.url})
            except OSError as e:
                failed = self.data.catalog.job(job_id)
                failed.status, failed.error, failed.finished_at = "failed", f"cannot start: {e}", _now()
                self.data.catalog.put(failed)
                return
            try:
                os.setpriority(os.PRIO_PROCESS, proc.pid, NICENESS)
            except (OSError, AttributeError):  # not on this platform: it still runs
                pass
            self._running[job_id] = proc
        job = self.data.catalog.job(job_id)
        job.status, job.started_at, job.pid = "running", _now(), proc.pid
        self.data.catalog.put(job)
        threading.Thread(target=self._watch, args=(job_id, proc), name=f"job-{job_id}",
                         daemon=True).start()

    def _watch(self, job_id: str, proc: subprocess.Popen) -> None:
        code = proc.wait()
        job = self.data.catalog.job(job_id)
        with self._lock:
            self._running.pop(job_id, None)
            cancelled = job_id in self._cancelling
            self._cancelling.discard(job_id)
        error = None if code == 0 else _last_line(self.paths(job_id).log) or f"exit {code}"
        self.conclude(job, cancelled, error)
        self._start_next()

    def conclude(self, job: Job, cancelled: bool, error: str | None) -> Job:
        """A job's process ended (here or on a worker): read its result from its folder,
        run what follows a good end, store it as final."""
        if cancelled:
            job.status = "cancelled"
        elif error is not None:
            job.status, job.error = "failed", error
        else:
            spec = JOB_KINDS[job.kind]
            try:
                job.result = spec.finish(job, spec.Params(**job.params), self.paths(job.id), self)
                job.status = "done"
            except Exception as e:  # a finished process whose output is unusable
                log.exception("job %s finished but its result could not be read", job.id)
                job.status, job.error = "failed", f"could not read the result: {e}"
        if job.status == "done" and self.on_done is not None:
            try:  # before the job is final, so whoever sees it end sees what followed
                self.on_done(job)
            except Exception:
                log.exception("after job %s", job.id)
        job.finished_at = _now()
        return self.data.catalog.put(job)

    # -- checkpoints --------------------------------------------------------------------------
    def register_checkpoint(self, path: Path, source: str, checkpoint_id: str) -> Checkpoint:
        return register_checkpoint(self.data, path, source, checkpoint_id)

    def events(self, job_id: str, offset: int = 0) -> tuple[list[dict], int]:
        """The job's events from byte `offset` on (whole lines only) and the next offset."""
        p = self.paths(job_id).events
        if not p.exists():
            return [], offset
        with open(p, "rb") as f:
            f.seek(offset)
            chunk = f.read()
        end = chunk.rfind(b"\n") + 1
        lines = chunk[:end].splitlines()
        return [json.loads(x) for x in lines if x.strip()], offset + end

    def log_tail(self, job_id: str, max_bytes: int = 20_000) -> str:
        p = self.paths(job_id).log
        if not p.exists():
            return ""
        with open(p, "rb") as f:
            f.seek(max(0, p.stat().st_size - max_bytes))
            return f.read().decode(errors="replace")


def _terminate_group(pid: int, sig: int) -> None:
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError, OSError):
        pass


def _is_job_process(pid: int, job_id: str) -> bool:
    """Whether `pid` is still that job's process (a pid is reused after it exits)."""
    try:
        env = Path(f"/proc/{pid}/environ").read_bytes()
    except OSError:
        return False
    return f"{JOB_ENV}={job_id}".encode() in env.split(b"\0")


def _last_line(path: Path) -> str:
    try:
        lines = [x for x in path.read_text(errors="replace").splitlines() if x.strip()]
    except OSError:
        return ""
    return lines[-1][-500:] if lines else ""


def _now() -> datetime:
    return datetime.now(UTC)


def job_json(job: Job) -> dict:
    return job.model_dump(mode="json")


