"""Checkpoints (listed, uploaded with checks) and deployment (load into the robot's policy
runtime, drive autonomously, roll back)."""

from __future__ import annotations

import asyncio
import logging
import re
import uuid
from datetime import UTC, datetime

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import FileResponse

from app.api_models import CheckpointOut
from app.control_loop import ControlLoop
from app.deploy import deploy_checkpoint
from app.http_edge import Name, StrictBody
from app.jobs import JobRunner
from app.routes.common import receive_checkpoint
from app.status import Deployment

log = logging.getLogger(__name__)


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
        stem = re.sub(r"[^A-Za-z0-9_.-]+", "-", name or "upload").strip("-.")[:40] or "upload"
        ckpt_id = f"{stem}-{datetime.now(UTC):%Y%m%d-%H%M%S}-{uuid.uuid4().hex[:4]}"
        final = runner.checkpoint_path(ckpt_id)
        await receive_checkpoint(request, runner.checkpoints_dir / f"{ckpt_id}.upload", final,
                                 name or "upload")
        try:
            row = await asyncio.to_thread(runner.register_checkpoint, final, "uploaded", ckpt_id)
        except Exception as e:  # checked a moment ago: only the catalog can fail here
            final.unlink(missing_ok=True)
            log.exception("listing upload %s failed", ckpt_id)
            raise HTTPException(422, f"cannot check this checkpoint ({type(e).__name__})") from None
        return row.model_dump(mode="json")

    @r.get("/api/checkpoints/{checkpoint_id}/file", response_class=FileResponse)
    def checkpoint_file(checkpoint_id: str):
        """The checkpoint's safetensors file (a worker evaluates it where it runs)."""
        ckpt = catalog.checkpoint(checkpoint_id)
        return FileResponse(runner.data.root / ckpt.path, media_type="application/octet-stream",
                            filename=f"{ckpt.id}.safetensors")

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
