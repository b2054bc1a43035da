"""Checks shared by the routers."""

from __future__ import annotations

from collections.abc import Callable

from fastapi import HTTPException, Request

from app.teleop import CLIENT_HEADER, Teleop
from sim.tasks import TASK_INDEX, TASKS


def check_task(task: str) -> None:
    if task not in TASK_INDEX:
        raise HTTPException(422, f"unknown task {task!r}; expected one of {', '.join(TASKS)}")



def driver_check(teleop: Teleop) -> Callable[[Request], None]:
    """A dependency for the routes that change the robot: a page that only watches (its
    `X-Smil-Client` is not the driver's) gets 409 with what to do."""
    def check(request: Request) -> None:
        teleop.check_may_change(request.headers.get(CLIENT_HEADER))
    return check
