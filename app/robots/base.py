"""The robot interface the control loop drives: connect, observe, act."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from sim.actions import Action
from sim.world import World


@dataclass(frozen=True)
class RobotConfig:
    """A backend's settings. Each backend has its own subclass (`Robot.config_class`); every
    field becomes a `smil serve` flag (`app/robots/flags.py`), its help in the field's
    metadata and its choices from a `Literal` type, so a backend's settings are written once."""

    width: int = field(default=320, metadata={"help": "camera frame width, pixels"})
    height: int = field(default=240, metadata={"help": "camera frame height, pixels"})


@dataclass(frozen=True)
class CameraFrame:
    seq: int
    capture_ns: int  # time.time_ns() when the image was taken
    rgb: np.ndarray  # (H, W, 3) uint8


class Robot(ABC):
    """A backend: a `kind` (its `--robot` name), a `config_class`, and the capabilities below.
    What a backend cannot do is said by its class, never discovered with hasattr."""

    kind: str = "robot"
    config_class: type[RobotConfig] = RobotConfig
    # The simulator's world when the robot drives one (the scripted expert, the 3D view and
    # the task rules need it), else None.
    world: World | None = None
    can_reset: bool = False  # software can put the robot at a task's start (reset_to)
    collisions: int = 0  # collisions (bumper presses) so far, for the status

    @classmethod
    @abstractmethod
    def from_config(cls, config: RobotConfig, dt: float) -> Robot:
        """The robot `config` describes, driven every `dt` seconds."""

    @abstractmethod
    def connect(self) -> None: ...

    @abstractmethod
    def read_latest_frame(self) -> CameraFrame:
        """The newest camera image; never waits for a new one."""

    @abstractmethod
    def send_command(self, action: Action, dt: float) -> None:
        """Execute the action for the next control period. Only the control loop calls
        this (it applies the emergency stop, DART noise and the limits first), so what the
        wheels do is always what the episode records as executed. Must not block: a real
        backend hands it to its serial writer."""

    @abstractmethod
    def pose(self) -> tuple[float, float, float]: ...

    @abstractmethod
    def environment(self) -> str | None: ...

    def stop(self) -> None:
        self.send_command(Action(0.0, 0.0), 0.0)

    @abstractmethod
    def disconnect(self) -> None: ...

    @property
    def map_name(self) -> str:
        return ""

    def reset_to(self, task: str, seed: int | None = None) -> tuple[float, float, float]:
        """Put the robot at a start pose of `task` (only where `can_reset`)."""
        raise NotImplementedError(f"the {self.kind} robot cannot be moved by software")

    def new_episode(self, seed: int) -> dict[str, str]:
        """A recording starts: a backend may change what it can per episode (the simulator
        its appearance). Returns what to note in the episode's metadata."""
        return {}

    def details(self) -> dict[str, object]:
        """What else the page shows about this robot (name -> value)."""
        return {}
