"""The simulated robot: the default backend. Free driving (no task rules) on a map."""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field

from app.robots.base import CameraFrame, Robot, RobotConfig
from sim.actions import Action
from sim.appearance import episode_look
from sim.env import SimEnv, as_world, start_pose
from sim.mapfile import load_map
from sim.tasks import Appearance, check_appearance
from sim.world import World


@dataclass(frozen=True)
class SimConfig(RobotConfig):
    map: str = field(default="floor3", metadata={"help": "the map NAME or PATH driven on"})
    appearance: Appearance = field(default="fixed", metadata={
        "help": "random gives every recording another look of the floor (materials, light, "
                "fog, colour, camera mounting), for human driving; wide recolours every "
                "material, any from the whole colour range (sim/appearance.py)"})


class SimRobot(Robot):
    kind = "sim"
    config_class = SimConfig
    can_reset = True

    def __init__(self, map_name: str = "floor3", width: int = 320, height: int = 240,
                 dt: float = 0.05, appearance: str = "fixed"):
        self.appearance = check_appearance(appearance)
        self.world: World = as_world(load_map(map_name))
        self._env = SimEnv(self.world, width, height, dt=dt)
        self._lock = threading.Lock()  # the loop steps it, the API may reset it
        self._seq = 0
        self.collisions = 0
        self.command = Action(0.0, 0.0)  # the motor command register
        self.actuations: deque[tuple[Action, int]] = deque(maxlen=2048)  # (command, time_ns)

    @classmethod
    def from_config(cls, config: SimConfig, dt: float) -> SimRobot:
        return cls(config.map, config.width, config.height, dt, config.appearance)

    @property
    def map_name(self) -> str:
        return self.world.spec.name

    def connect(self) -> None:
        self.reset_to("traverse_hallway")

    def reset_to(self, task: str, seed: int | None = None) -> tuple[float, float, float]:
        """Put the robot at a task's start pose (jittered by the seed)."""
        pose = start_pose(self.world, task, seed)
        with self._lock:
            self._env.reset(None, pose=pose)
        return pose

    def read_latest_frame(self) -> CameraFrame:
        with self._lock:
            rgb = self._env.renderer.render(self._env.pose)
            self._seq += 1
            return CameraFrame(self._seq, time.time_ns(), rgb)

    def send_command(self, action: Action, dt: float) -> None:
        """Set the command and advance the world one control period with it."""
        if action != self.command:
            self.command = action
            self.actuations.append((action, time.time_ns()))
        if dt <= 0:
            return
        with self._lock:
            _, info = self._env.step(self.command)
        self.collisions = info.collisions

    def new_episode(self, seed: int) -> dict[str, str]:
        """Unless the appearance is fixed, every recording sees the floor anew (sim.appearance):
        other materials, light, fog, colour and camera mounting; the floor itself is the same."""
        look = episode_look(self.world.spec, seed, self.appearance)
        if look is not None:
            with self._lock:
                self._env.set_look(*look)
        return {"appearance": self.appearance, "appearance_seed": str(seed)}

    def pose(self) -> tuple[float, float, float]:
        return self._env.pose

    def environment(self) -> str | None:
        return self._env.environment

    def disconnect(self) -> None:
        pass
