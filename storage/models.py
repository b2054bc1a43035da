"""Catalog tables (SQLModel). The MCAP files are the source of truth for frames; these
hold what is known about each episode and what the user decided about it."""

from __future__ import annotations

from datetime import UTC, datetime

from sqlmodel import JSON, Column, Field, SQLModel


def utcnow() -> datetime:
    return datetime.now(UTC)


class Episode(SQLModel, table=True):
    id: str = Field(primary_key=True)
    task: str = Field(index=True)
    task_index: int
    mode: str = Field(index=True)
    robot: str
    map: str
    dart_iteration: int = Field(default=0, index=True)
    start_time: datetime
    duration_s: float = 0.0
    frames: int = 0
    dropped: int = 0
    trim_start: int = 0  # first frame used (inclusive)
    trim_end: int | None = None  # one past the last frame used; None: to the end
    deleted: bool = Field(default=False, index=True)
    deleted_at: datetime | None = None
    recovered: bool = False
    outcome: str | None = None  # "success", a failure reason, "stopped", "interrupted"
    notes: str = ""
    # [[from_frame, task, task_index], ...]: the task from that frame on
    relabels: list = Field(default_factory=list, sa_column=Column(JSON, nullable=False))
    # {"frame": k, "before": "hallway", "after": "classroom"} or None
    env_change: dict | None = Field(default=None, sa_column=Column(JSON, nullable=True))
    # autonomous episodes: how often and where the person took over, and the policy's share
    interventions: int = Field(default=0, index=True)
    # [[first, end), ...] of recorded frames: the person's takeovers, and where the policy
    # drove (its own commands are those frames' labels: never a demonstration by default)
    intervention_spans: list = Field(default_factory=list, sa_column=Column(JSON, nullable=False))
    policy_spans: list = Field(default_factory=list, sa_column=Column(JSON, nullable=False))
    autonomy: float | None = None  # of frames driven by the policy; None: not autonomous
    file: str  # relative to the data folder
    file_size: int = 0
    updated_at: datetime = Field(default_factory=utcnow)

    @property
    def used_range(self) -> tuple[int, int]:
        end = self.frames if self.trim_end is None else min(self.trim_end, self.frames)
        return max(0, self.trim_start), max(end, 0)

    def to_json(self) -> dict:
        """The episode as the API and `smil episodes --json` show it."""
        return self.model_dump(mode="json") | {"used_frames": list(self.used_range)}


class DartIteration(SQLModel, table=True):
    id: int | None = Field(default=None, primary_key=True)
    iteration: int = Field(index=True, unique=True)
    alpha: float
    horizon: float  # T, steps per trajectory
    sigma_hat: list = Field(sa_column=Column(JSON, nullable=False))  # 2x2
    sigma_alpha: list = Field(sa_column=Column(JSON, nullable=False))  # 2x2
    checkpoint_id: str | None = None
    samples: int = 0
    episodes: list = Field(default_factory=list, sa_column=Column(JSON, nullable=False))
    created_at: datetime = Field(default_factory=utcnow)


class DaggerIteration(SQLModel, table=True):
    """One iteration of `smil dagger`: a policy drove under the expert's watch, and how much
    the expert had to take over (interventions per minute falling is the loop working)."""

    id: int | None = Field(default=None, primary_key=True)
    iteration: int = Field(index=True, unique=True)
    checkpoint_id: str | None = None  # the policy that drove (None: iteration 0, the expert)
    trained_checkpoint_id: str | None = None  # trained on everything up to this iteration
    episodes: int = 0
    frames: int = 0
    interventions: int = 0
    minutes: float = 0.0  # driven
    interventions_per_minute: float | None = None
    autonomy: float | None = None  # share of the frames the policy drove
    success_rate: float | None = None  # of the episodes it drove, the expert's help included
    created_at: datetime = Field(default_factory=utcnow)


class Job(SQLModel, table=True):
    """A job run as its own process (train, eval, dart_estimate); see app.jobs."""

    __tablename__ = "trainingjob"  # its name since the first catalog: every kind of job

    id: str = Field(primary_key=True)
    kind: str  # train, eval, dart_estimate
    status: str = Field(default="queued", index=True)  # queued, running, done, failed, ...
    runs_on: str = "local"  # "local": the server's own runner; "worker": a `smil worker` claims it
    worker: str | None = None  # the worker that claimed it
    # the server whose runner runs a local job: a server sharing the catalog leaves it alone
    server: str | None = None
    heartbeat_at: datetime | None = None  # the worker's last word (a silent worker is gone)
    cancel_requested: bool = False  # cancelled from the page: the worker stops it
    params: dict = Field(default_factory=dict, sa_column=Column(JSON, nullable=False))
    checkpoint_id: str | None = None
    error: str | None = None
    log_path: str | None = None
    result: dict | None = Field(default=None, sa_column=Column(JSON, nullable=True))
    pid: int | None = None
    created_at: datetime = Field(default_factory=utcnow)
    started_at: datetime | None = None
    finished_at: datetime | None = None


class Checkpoint(SQLModel, table=True):
    id: str = Field(primary_key=True)
    path: str
    variant: str
    preset: str
    metrics: dict = Field(default_factory=dict, sa_column=Column(JSON, nullable=False))
    dataset_hash: str = ""
    size: int = 0
    source: str = "trained"  # trained, uploaded
    created_at: datetime = Field(default_factory=utcnow)
