"""Response models of the catalog routes (jobs, checkpoints, episodes, DART), so that
`/openapi.json` describes what they answer; `app/status.py` has the status document's.
Job kinds and statuses are Literals; a job's result is a union by kind, told apart by
the fields only that kind's result has."""

from __future__ import annotations

import typing
from datetime import datetime
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from app.status import Mode

JobKind = Literal["train", "eval", "dart_estimate"]
JobStatus = Literal["queued", "running", "done", "failed", "cancelled", "interrupted"]
JOB_STATUSES: tuple[str, ...] = typing.get_args(JobStatus)


class Open(BaseModel):
    """A document that may carry more than its declared fields (what a command printed)."""

    model_config = ConfigDict(extra="allow")


class TrainResult(Open):
    checkpoint_id: str
    # numbers and names; lists: whose corrections it trained on (checkpoints, iterations),
    # the cameras its frames were recorded at ([[w, h], ...])
    metrics: dict[str, float | int | str | list[str] | list[int] | list[float] | list[list[int]] | None]
    deployed: bool | None = None  # "train and deploy" only
    deploy_error: str | None = None


class TaskRate(Open):
    trials: int
    success_rate: float
    ci95: list[float]
    mean_duration_s: float
    std_duration_s: float


class EvalResult(Open):
    """`smil eval --json`: per task pooled over the floors, and per floor."""

    map: str
    tasks: dict[str, TaskRate]
    floors: dict[str, dict[str, TaskRate]]


class DartNoiseFields(BaseModel):
    """An estimate of the supervisor's noise: Σ̂ over `samples`, and Σ_α = α / (T tr Σ̂) Σ̂."""

    alpha: float
    horizon: float
    sigma_hat: list[list[float]]
    sigma_alpha: list[list[float]]
    samples: int


class DartEstimateResult(Open, DartNoiseFields):
    """`smil dart-estimate --json`: Σ̂ and Σ_α for the next iteration, not yet applied."""

    next_iteration: int
    episodes: list[str]


class JobOut(BaseModel):
    id: str
    kind: JobKind
    status: JobStatus
    params: dict
    checkpoint_id: str | None
    error: str | None
    log_path: str | None
    result: TrainResult | EvalResult | DartEstimateResult | None
    pid: int | None
    runs_on: Literal["local", "worker"]  # this server's runner, or a `smil worker`
    worker: str | None  # the worker running it
    server: str | None  # the server whose runner runs a local job (smil serve --name)
    heartbeat_at: datetime | None  # the worker's last report
    cancel_requested: bool
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None


class CheckpointOut(BaseModel):
    id: str
    path: str
    variant: str
    preset: str
    metrics: dict
    dataset_hash: str
    size: int
    source: Literal["trained", "uploaded"]
    created_at: datetime
    deployed: bool = False  # the one that drives in autonomous mode


class EpisodeOut(BaseModel):
    id: str
    task: str
    task_index: int
    mode: str
    robot: str
    map: str
    dart_iteration: int
    start_time: datetime
    duration_s: float
    frames: int
    dropped: int
    trim_start: int
    trim_end: int | None
    used_frames: Annotated[list[int], Field(min_length=2, max_length=2)]  # [first, one past last]
    deleted: bool
    deleted_at: datetime | None
    recovered: bool
    outcome: str | None
    notes: str
    relabels: list[list[int | str]]  # [from_frame, task, task_index] each
    env_change: dict | None
    interventions: int  # takeovers by the person, in autonomous mode
    intervention_spans: list[list[int]]  # [first, end) recorded frames of each
    policy_spans: list[list[int]]  # [first, end) recorded frames the policy drove
    autonomy: float | None  # share of the frames the policy drove; None: not autonomous
    file: str
    file_size: int
    updated_at: datetime


class DartIterationOut(DartNoiseFields):
    iteration: int
    checkpoint_id: str | None
    episodes: int  # how many were held out


class DaggerIterationOut(BaseModel):
    """One iteration of `smil dagger` (storage/models.DaggerIteration)."""

    iteration: int
    checkpoint_id: str | None  # the policy that drove; None: the expert's demonstrations
    trained_checkpoint_id: str | None
    episodes: int
    frames: int
    interventions: int
    minutes: float
    interventions_per_minute: float | None
    autonomy: float | None
    success_rate: float | None


class DartOut(BaseModel):
    enabled: bool
    alpha: float
    iteration: int
    sigma: list[list[float]]
    history: list[DartIterationOut]
    dagger: list[DaggerIterationOut]  # the corrections loop's iterations, when one ran here


# -- the control routes (app/server.py) and the review and training-form routes -------------
class Health(BaseModel):
    ok: bool


class TaskSet(BaseModel):
    task: str
    index: int
    finished_episode: str | None = None  # a recording ended by the task change...
    episode_id: str | None = None  # ...and the one that continues under the new task


class ModeSet(BaseModel):
    mode: Mode


class RobotReset(BaseModel):
    pose: Annotated[list[float], Field(min_length=3, max_length=3)]  # x, y (m), heading (rad)
    task: str


class RecordingStarted(BaseModel):
    episode_id: str


class RecordingStopped(BaseModel):
    episode_id: str
    frames: int
    discarded: bool = False  # shorter than the minimum: set aside (restorable in Episodes)


class Estop(BaseModel):
    engaged: bool


class TeleopLimits(BaseModel):
    max_throttle: float
    takeover_hold_s: float  # released input this long hands a takeover back to the policy


class EpisodeSeries(BaseModel):
    """Per recorded frame of an episode, the edits applied: the review chart's data."""

    t: list[float]  # s from the first frame
    label_steering: list[float]
    label_throttle: list[float]
    executed_steering: list[float]
    executed_throttle: list[float]
    task_index: list[int]
    environment: list[int]  # index into /api/meta's environments


class SplitCount(BaseModel):
    train: int
    val: int


class SelectionSummary(BaseModel):
    episodes: int
    frames: int
    frames_by_task: dict[str, int]
    split: dict[str, SplitCount]  # per task: frames in the training and validation split
    corrections: int  # of those frames, a person's corrections of a deployed policy
    problems: list[str]  # what to know before training, in plain words


class FloorCount(BaseModel):
    name: str
    episodes: int
