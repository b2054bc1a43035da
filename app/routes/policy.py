"""Checkpoints (listed, uploaded with checks) and deployment (load into the robot's policy
runtime, drive autonomously, roll back)."""

from __future__ import annotations

import asyncio
import logging
import os
import re
import uuid
from datetime import UTC, datetime

from fastapi import APIRouter, HTTPException, Request

from app.api_models import CheckpointOut
from app.control_loop import ControlLoop
from app.deploy import deploy_checkpoint
from app.http_edge import Name, StrictBody
from app.jobs import JobRunner
from app.status import Deployment

log = logging.getLogger(__name__)
UPLOAD_CHUNK = 1 << 20


class DeployBody(StrictBody):
    checkpoint_id: Name


def router(runner: JobRunner, loop: ControlLoop, auth, driver) -> APIRouter:
    r = APIRouter(dependencies=[auth])
    catalog = runner.data.catalog

    @r.get("/api/checkpoints", response_model=list[CheckpointOut])
    def checkpoints():
        deployed = loop.policy.current.checkpoint_id if loop.policy.current else None
        return [c.model_dump(mode="json") | {"deployed": c.id == deployed}
                for c in reversed(catalog.checkpoints())]

    @r.post("/api/checkpoints", response_model=CheckpointOut)
    async def upload_checkpoint(request: Request, name: str | None = None):
        """The request body is the checkpoint file (application/octet-stream). It is
        listed only after it loads as a SMIL checkpoint: safetensors, never a pickle."""
        from trainer.checkpoint import MAX_BYTES

        declared = request.headers.get("content-length")
        if declared and declared.isdigit() and int(declared) > MAX_BYTES:
            raise HTTPException(413, f"checkpoint of {declared} bytes is larger than the "
                                     f"{MAX_BYTES} allowed")
        stem = re.sub(r"[^A-Za-z0-9_.-]+", "-", name or "upload").strip("-.")[:40] or "upload"
        ckpt_id = f"{stem}-{datetime.now(UTC):%Y%m%d-%H%M%S}-{uuid.uuid4().hex[:4]}"
        part = runner.checkpoints_dir / f"{ckpt_id}.upload"
        size = 0
        try:
            with open(part, "wb") as f:
                async for chunk in request.stream():
                    size += len(chunk)
                    if size > MAX_BYTES:
                        raise HTTPException(413, f"checkpoint larger than the {MAX_BYTES} "
                                                 "bytes allowed")
                    await asyncio.to_thread(f.write, chunk)
            if size == 0:
                raise HTTPException(422, "empty upload: send the checkpoint file as the body")
            final = runner.checkpoint_path(ckpt_id)
            os.replace(part, final)
            try:
                row = await asyncio.to_thread(runner.register_checkpoint, final, "uploaded", ckpt_id)
            except Exception as e:  # nothing is left behind, whatever went wrong
                final.unlink(missing_ok=True)
                if not isinstance(e, ValueError):  # CheckpointError: not ours, damaged, wrong tasks
                    log.exception("checking upload %s failed", ckpt_id)
                    e = ValueError(f"cannot check this checkpoint ({type(e).__name__})")
                raise HTTPException(422, str(e).replace(str(final), name or "upload")) from None
        finally:
            part.unlink(missing_ok=True)
        return row.model_dump(mode="json")

    @r.post("/api/deploy", response_model=Deployment, dependencies=[driver])
    def deploy(body: DeployBody):
        return deploy_checkpoint(catalog, runner.data.root, loop, body.checkpoint_id)

    @r.post("/api/deploy/rollback", response_model=Deployment, dependencies=[driver])
    def rollback():
        try:
            loop.rollback()
        except LookupError as e:
            raise HTTPException(409, str(e)) from None
        return Deployment(mode=loop.mode, policy=loop.policy.describe())

    return r
