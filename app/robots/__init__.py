"""Robot backends behind one small interface (`app.robots.base.Robot`)."""

from app.robots.base import CameraFrame, Robot, RobotOptions
from app.robots.create2 import Create2Robot
from app.robots.sim_robot import SimRobot

ROBOTS: dict[str, type[Robot]] = {"sim": SimRobot, "create2": Create2Robot}

__all__ = ["CameraFrame", "Create2Robot", "ROBOTS", "Robot", "RobotOptions", "SimRobot"]
