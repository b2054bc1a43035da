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


class Job(SQLModel, table=True):
    """A job run as its own process (train, eval, dart_estimate); see app.jobs."""

    __tablename__ = "trainingjob"  # its name since the first catalog: every kind of job

    id: str = Field(primary_key=True)
    kind: str  # train, eval, dart_estimate
    status: str = "queued"  # queued, running, done, failed, cancelled, interrupted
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
