"""The robot interface the control loop drives: connect, observe, act."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from sim.actions import Action


@dataclass(frozen=True)
class RobotOptions:
    """What `smil serve` knows about the robot to build; each backend takes what it needs."""

    map: str = "floor3"  # sim: the map driven on; create2 with the emulator: its map
    width: int = 320  # camera frame size
    height: int = 240
    dt: float = 0.05  # control period, s
    serial: str = "/dev/ttyUSB0"  # create2: the serial port (any pyserial URL) or "emulator"
    camera: str = "0"  # create2: an OpenCV camera index or device path
    appearance: str = "fixed"  # sim: "random" draws a new look for every recording


@dataclass(frozen=True)
class CameraFrame:
    seq: int
    capture_ns: int  # time.time_ns() when the image was taken
    rgb: np.ndarray  # (H, W, 3) uint8


class Robot(ABC):
    kind: str = "robot"
    supports_expert: bool = False  # the scripted expert needs the simulator's map knowledge

    @classmethod
    @abstractmethod
    def from_options(cls, options: RobotOptions) -> Robot: ...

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

    def new_episode(self, seed: int) -> dict[str, str]:
        """A recording starts: a backend may change what it can per episode (the simulator
        its appearance). Returns what to note in the episode's metadata."""
        return {}

    def details(self) -> dict[str, object]:
        """What else the page shows about this robot (name -> value)."""
        return {}
