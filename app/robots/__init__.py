"""Robot backends behind one small interface (`app.robots.base.Robot`). A new backend is
one module (its `Robot` subclass and its `RobotConfig`) and one entry in BACKENDS."""

from app.robots.base import CameraFrame, Robot, RobotConfig
from app.robots.create2 import Create2Config, Create2Robot
from app.robots.sim_robot import SimConfig, SimRobot

BACKENDS: tuple[type[Robot], ...] = (SimRobot, Create2Robot)
ROBOTS: dict[str, type[Robot]] = {backend.kind: backend for backend in BACKENDS}


def build_robot(config: RobotConfig, dt: float) -> Robot:
    """The robot of the backend whose config class `config` is."""
    by_config = {backend.config_class: backend for backend in BACKENDS}
    if type(config) not in by_config:
        raise TypeError(f"no robot backend takes a {type(config).__name__}")
    return by_config[type(config)].from_config(config, dt)

__all__ = ["CameraFrame", "Create2Config", "Create2Robot", "ROBOTS", "Robot", "RobotConfig",
           "SimConfig", "SimRobot", "build_robot"]
