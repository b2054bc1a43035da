"""Robot backends behind one small interface (`app.robots.base.Robot`)."""

from app.robots.base import CameraFrame, Robot
from app.robots.sim_robot import SimRobot

ROBOTS: dict[str, type[Robot]] = {"sim": SimRobot}

__all__ = ["CameraFrame", "ROBOTS", "Robot", "SimRobot"]
