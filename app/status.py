"""The status document (`GET /api/status`, and the teleop socket's status messages) as
typed models: the control loop's own part (`LoopSnapshot`, from `ControlLoop.snapshot()`)
and what the server adds around it. `/openapi.json` describes it from these."""

from __future__ import annotations

import typing
from typing import Annotated, Literal

from pydantic import BaseModel, Field

Mode = Literal["manual", "expert", "autonomous"]
MODES: tuple[str, ...] = typing.get_args(Mode)


class CommandValue(BaseModel):
    steering: float
    throttle: float


class RecordingStatus(BaseModel):
    episode_id: str
    task: str
    frames: int
    dropped: int
    duration_s: float
    time_limit_s: float | None = None  # in the simulator: the task's time limit (Table I)
    task_time_s: float | None = None  # and the time under its rules so far


class EndedEpisode(BaseModel):
    """The recording that ended last: by a person, a task switch or the task's own rules."""

    episode_id: str
    task: str
    outcome: str | None  # "success", a failure reason, "stopped", "task_switched"
    frames: int
    duration_s: float
    ended_by: Literal["person", "task"]
    why: str | None  # the outcome in words, when the task's rules ended it
    discarded: bool  # shorter than the minimum: set aside (soft-deleted)


class SectionTiming(BaseModel):
    mean_ms: float
    p99_ms: float


class LoopTiming(BaseModel):
    hz: float
    period_p99_ms: float
    period_p50_ms: float
    target_hz: float
    sections: dict[str, SectionTiming]


class DartStatus(BaseModel):
    enabled: bool
    iteration: int


class PolicyStatus(BaseModel):
    checkpoint_id: str | None
    variant: str
    preset: str
    input_size: list[int]
    inference_ms: float
    previous_id: str | None
    tasks: list[str]  # the tasks it was trained on; it drives no other


class Deployment(BaseModel):
    """What drives after a deploy or a rollback."""

    mode: Mode
    policy: PolicyStatus | None


class TakeoverStatus(BaseModel):
    """Autonomous mode: who drives this instant and both commands, side by side."""

    driver: Literal["policy", "person"]
    interventions: int  # in the episode being recorded, else since autonomous mode began
    policy: CommandValue  # the policy's own command this cycle
    person: CommandValue | None  # the driver's, while the deadman holds


class LoopSnapshot(BaseModel):
    """The control loop at one instant: what it drives with and how it keeps time."""

    mode: Mode
    estop: bool
    task: str
    task_index: int
    recording: RecordingStatus | None
    recording_error: str | None
    last_episode: EndedEpisode | None
    loop: LoopTiming
    command: CommandValue  # what the robot executed last cycle
    label: CommandValue  # the supervisor's command it came from
    dart: DartStatus
    policy: PolicyStatus | None
    takeover: TakeoverStatus | None  # in autonomous mode
    stale_frames: int


class RobotStatus(BaseModel):
    kind: str
    map: str
    pose: Annotated[list[float], Field(min_length=3, max_length=3)]  # x, y, yaw
    environment: str | None
    collisions: int
    details: dict[str, str | int | float | bool | None]


class StorageStatus(BaseModel):
    free_bytes: int | None
    low: bool


class TeleopStatus(BaseModel):
    max_throttle: float
    takeover_hold_s: float
    refused: int
    accepted: int


class CameraStatus(BaseModel):
    viewers: int
    published: int
    stale_frames: int


class Status(LoopSnapshot):
    """`GET /api/status` and the teleop socket's status messages: the loop's snapshot and
    what the server knows beside it."""

    robot: RobotStatus
    storage: StorageStatus
    driver: bool
    teleop: TeleopStatus
    jobs: list[str]
    camera: CameraStatus
    viser_url: str | None
