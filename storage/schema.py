"""What one recorded frame holds, and the MCAP channels it is written to (docs/architecture.md)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

TOPIC_IMAGE = "/camera/image"
TOPIC_POSE = "/robot/pose"
TOPIC_LABEL = "/command/label"
TOPIC_EXECUTED = "/command/executed"
TOPIC_TASK = "/task"
TOPIC_ENVIRONMENT = "/environment"
TOPIC_DART = "/dart/noise"
TOPIC_POLICY = "/command/policy"  # autonomous frames: the policy's own command
TOPIC_INTERVENTION = "/intervention"  # autonomous frames: the person overrides the policy
PER_FRAME_TOPICS = (TOPIC_IMAGE, TOPIC_POSE, TOPIC_LABEL, TOPIC_EXECUTED, TOPIC_TASK,
                    TOPIC_ENVIRONMENT)
METADATA_EPISODE = "episode"  # written first: who, what, where
METADATA_END = "episode_end"  # written on finish: frames, dropped, outcome

SOURCES = ("human", "expert", "policy")
MAX_DART_ITERATION = 10_000  # far past any real run; every catalog column holds it


def _object_schema(name: str, properties: dict, required: list[str]) -> bytes:
    return json.dumps({"title": name, "type": "object", "properties": properties,
                       "required": required}).encode()


JSON_SCHEMAS: dict[str, tuple[str, bytes]] = {  # topic -> (schema name, JSON Schema)
    TOPIC_LABEL: ("smil.Command", _object_schema("smil.Command", {
        "steering": {"type": "number", "minimum": -1, "maximum": 1},
        "throttle": {"type": "number", "minimum": -1, "maximum": 1},
        "source": {"type": "string", "enum": list(SOURCES)}}, ["steering", "throttle", "source"])),
    TOPIC_EXECUTED: ("smil.Command", b""),  # same schema as the label, registered once
    TOPIC_TASK: ("smil.Task", _object_schema("smil.Task", {
        "task": {"type": "string"}, "index": {"type": "integer"}}, ["task", "index"])),
    TOPIC_ENVIRONMENT: ("smil.Environment", _object_schema("smil.Environment", {
        "label": {"type": "string", "enum": ["hallway", "classroom"]}}, ["label"])),
    TOPIC_DART: ("smil.DartNoise", _object_schema("smil.DartNoise", {
        "iteration": {"type": "integer"}, "alpha": {"type": "number"},
        "sigma": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}},
        ["iteration", "alpha", "sigma"])),
    TOPIC_POLICY: ("smil.Command", b""),
    TOPIC_INTERVENTION: ("smil.Intervention", _object_schema("smil.Intervention", {
        "active": {"type": "boolean"}}, ["active"])),
}


@dataclass(frozen=True, slots=True)
class Command:
    steering: float
    throttle: float
    source: str = "expert"


@dataclass(frozen=True, slots=True)
class DartNoise:
    iteration: int
    alpha: float
    sigma: tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True, slots=True)
class FrameRecord:
    """One control step as recorded. `time_ns` is the frame's log_time: the control tick's
    time (time.time_ns clock, or simulated time from the episode's start), strictly
    increasing; `capture_ns` the camera's own capture time (the image's timestamp; None:
    the tick's), which repeats when a camera hands back the same image; `dart` only when
    the noise changed; `policy` and `intervention` only on autonomous frames (the label is
    then the person's command on an intervention frame, the policy's on the others)."""

    time_ns: int
    jpeg: bytes
    label: Command
    executed: Command
    task: str
    task_index: int
    environment: str
    pose: tuple[float, float, float]  # x, y, yaw in the map frame
    dart: DartNoise | None = None
    capture_ns: int | None = None
    policy: Command | None = None  # autonomous frames: the policy's own command
    intervention: bool | None = None  # autonomous frames: the person's command overrode it


@dataclass(frozen=True)
class EpisodeMeta:
    """The `episode` metadata record: at least id, task, mode, robot, map, dart_iteration."""

    id: str
    task: str
    task_index: int
    mode: str  # manual, expert, autonomous
    robot: str  # sim, create2
    map: str
    dart_iteration: int = 0
    start_time_ns: int = 0
    extra: dict[str, str] = field(default_factory=dict)

    def to_metadata(self) -> dict[str, str]:
        return {"id": self.id, "task": self.task, "task_index": str(self.task_index),
                "mode": self.mode, "robot": self.robot, "map": self.map,
                "dart_iteration": str(self.dart_iteration),
                "start_time_ns": str(self.start_time_ns), **self.extra}

    @classmethod
    def from_metadata(cls, d: dict[str, str]) -> EpisodeMeta:
        known = {"id", "task", "task_index", "mode", "robot", "map", "dart_iteration",
                 "start_time_ns"}
        return cls(id=d["id"], task=d["task"], task_index=int(d.get("task_index", -1)),
                   mode=d.get("mode", ""), robot=d.get("robot", ""), map=d.get("map", ""),
                   dart_iteration=int(d.get("dart_iteration", 0)),
                   start_time_ns=int(d.get("start_time_ns", 0)),
                   extra={k: v for k, v in d.items() if k not in known})


@dataclass(frozen=True)
class EpisodeEnd:
    """The `episode_end` metadata record, written when an episode finishes."""

    frames: int
    dropped: int
    duration_s: float
    outcome: str | None  # "success", a failure reason, "stopped", "interrupted" or None
    recovered: bool = False  # salvaged from an unfinished recording
    # [[first, end), ...] of recorded frames in autonomous mode: where the policy drove (its
    # own command is the label), and where the person overrode it (theirs is)
    policy_spans: tuple[tuple[int, int], ...] = ()
    intervention_spans: tuple[tuple[int, int], ...] = ()

    def to_metadata(self) -> dict[str, str]:
        return {"frames": str(self.frames), "dropped": str(self.dropped),
                "duration_s": f"{self.duration_s:.6f}", "outcome": self.outcome or "",
                "recovered": "true" if self.recovered else "false",
                "policy_spans": json.dumps([list(s) for s in self.policy_spans]),
                "intervention_spans": json.dumps([list(s) for s in self.intervention_spans])}

    @classmethod
    def from_metadata(cls, d: dict[str, str]) -> EpisodeEnd:
        def spans(key: str) -> tuple[tuple[int, int], ...]:
            return tuple(tuple(s) for s in json.loads(d.get(key) or "[]"))
        return cls(int(d["frames"]), int(d.get("dropped", 0)), float(d.get("duration_s", 0)),
                   d.get("outcome") or None, d.get("recovered") == "true",
                   spans("policy_spans"), spans("intervention_spans"))

JPEG_QUALITY = 90  # of recorded camera frames; the policy runtime sees frames encoded alike
