"""Checks shared by the routers."""

from __future__ import annotations

from fastapi import HTTPException

from sim.tasks import TASK_INDEX, TASKS


def check_task(task: str) -> None:
    if task not in TASK_INDEX:
        raise HTTPException(422, f"unknown task {task!r}; expected one of {', '.join(TASKS)}")

