"""Jobs: start (train, eval, dart_estimate), list, show, follow (server-sent events),
read the log, cancel. The jobs run as processes (app.jobs); these routes only talk to
the runner and read the job's files."""

from __future__ import annotations

import asyncio
import json
from typing import Literal

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import PlainTextResponse, StreamingResponse
from pydantic import BaseModel, ConfigDict, ValidationError

from app.api_models import JobOut
from app.http_edge import error_detail
from app.jobs import FINAL, JOB_KINDS, JobRunner, job_json

POLL_S = 0.25


class JobBody(BaseModel):
    model_config = ConfigDict(extra="allow")  # the kind's own parameters, checked by its model
    kind: str
    runs_on: Literal["local", "worker"] | None = None  # None: where the server runs jobs


def router(runner: JobRunner, auth, may_change) -> APIRouter:
    r = APIRouter(dependencies=[auth])

    @r.post("/api/jobs", response_model=JobOut)
    def start_job(body: JobBody, request: Request):
        params = body.model_extra or {}
        if params.get("deploy"):  # "train and deploy" puts its checkpoint on the robot
            may_change(request)
        return submit(runner, body.kind, params, body.runs_on)

    @r.get("/api/jobs", response_model=list[JobOut])
    def jobs():
        return [job_json(j) for j in reversed(runner.data.catalog.jobs())]

    @r.get("/api/jobs/{job_id}", response_model=JobOut)
    def job(job_id: str):
        return job_json(runner.data.catalog.job(job_id))

    @r.get("/api/jobs/{job_id}/log", response_class=PlainTextResponse)
    def job_log(job_id: str):
        runner.data.catalog.job(job_id)
        return runner.log_tail(job_id)

    @r.delete("/api/jobs/{job_id}", response_model=JobOut)
    def cancel_job(job_id: str):
        return job_json(runner.cancel(job_id))

    @r.get("/api/jobs/{job_id}/events")
    async def job_events(job_id: str):
        """Every event so far, then new ones as the job writes them; a final `end` event
        carries the job as it ended."""
        runner.data.catalog.job(job_id)

        async def stream():
            offset = 0
            while True:
                events, offset = await asyncio.to_thread(runner.events, job_id, offset)
                for ev in events:
                    yield f"data: {json.dumps(ev)}\n\n"
                job = await asyncio.to_thread(runner.data.catalog.job, job_id)
                if job.status in FINAL and not events:
                    yield f"event: end\ndata: {json.dumps(job_json(job))}\n\n"
                    return
                await asyncio.sleep(POLL_S)

        return StreamingResponse(stream(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache"})

    return r


def submit(runner: JobRunner, kind: str, params: dict, runs_on: str | None = None) -> dict:
    if kind not in JOB_KINDS:
        raise HTTPException(422, f"unknown job kind {kind!r}; expected one of {', '.join(JOB_KINDS)}")
    try:
        return job_json(runner.submit(kind, params, runs_on))
    except ValidationError as e:
        raise HTTPException(422, error_detail(e.errors())) from None
