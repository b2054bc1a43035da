"""Checks shared by the routers."""

from __future__ import annotations

import asyncio
import importlib
import logging
import os
from collections.abc import Callable
from pathlib import Path

from fastapi import HTTPException, Request

from app.teleop import CLIENT_HEADER, Teleop
from sim.tasks import TASK_INDEX, TASKS


def check_task(task: str) -> None:
    if task not in TASK_INDEX:
        raise HTTPException(422, f"unknown task {task!r}; expected one of {', '.join(TASKS)}")


log = logging.getLogger(__name__)


async def receive_checkpoint(request: Request, part: Path, final: Path, shown_as: str) -> None:
    """A checkpoint file in the request body (application/octet-stream), streamed to `part`,
    checked (loads as a SMIL checkpoint: safetensors, never a pickle, weights that fit) and
    only then moved to `final`. 413 past the size limit, 422 for anything it cannot check;
    nothing is left behind either way."""
    # the first import of torch takes seconds: never on the event loop (camera, teleop)
    checkpoint = await asyncio.to_thread(importlib.import_module, "trainer.checkpoint")
    MAX_BYTES, load_checkpoint = checkpoint.MAX_BYTES, checkpoint.load_checkpoint  # noqa: N806
    declared = request.headers.get("content-length")
    if declared and declared.isdigit() and int(declared) > MAX_BYTES:
        raise HTTPException(413, f"checkpoint of {declared} bytes is larger than the "
                                 f"{MAX_BYTES} allowed")
    size = 0
    try:
        with open(part, "wb") as f:
            async for chunk in request.stream():
                size += len(chunk)
                if size > MAX_BYTES:
                    raise HTTPException(413, f"checkpoint larger than the {MAX_BYTES} bytes allowed")
                await asyncio.to_thread(f.write, chunk)
        if size == 0:
            raise HTTPException(422, "empty upload: send the checkpoint file as the body")
        try:
            await asyncio.to_thread(load_checkpoint, part)
        except Exception as e:
            if not isinstance(e, ValueError):  # CheckpointError: not ours, damaged, wrong tasks
                log.exception("checking the upload %s failed", part.name)
                e = ValueError(f"cannot check this checkpoint ({type(e).__name__})")
            raise HTTPException(422, str(e).replace(str(part), shown_as)) from None
        os.replace(part, final)
    finally:
        part.unlink(missing_ok=True)


def driver_check(teleop: Teleop) -> Callable[[Request], None]:
    """A dependency for the routes that change the robot: a page that only watches (its
    `X-Smil-Client` is not the driver's) gets 409 with what to do."""
    def check(request: Request) -> None:
        teleop.check_may_change(request.headers.get(CLIENT_HEADER))
    return check
