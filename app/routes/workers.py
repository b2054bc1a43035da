"""The routes a `smil worker` uses (app.remote_jobs has the rules): claim a queued job,
report its events and log, send its checkpoint back, say how it ended. Behind the same
token as every route; a worker that no longer holds a job gets 409."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Request
from pydantic import BaseModel, Field

from app.api_models import EpisodeOut, JobKind, JobOut
from app.http_edge import Name, StrictBody
from app.jobs import JOB_KINDS, job_json
from app.remote_jobs import WorkerJobs
from app.routes.common import receive_checkpoint

MAX_EVENTS = 2000  # a report's; a worker sends more as several reports


class ClaimBody(StrictBody):
    worker: Name
    kinds: list[JobKind] = Field(default_factory=lambda: list(JOB_KINDS), min_length=1)


class Claim(BaseModel):
    """A job for the worker (None: nothing queued), with what it reads from here."""

    job: JobOut | None
    episodes: list[EpisodeOut] = []  # their rows: trim, labels, deleted
    maps: dict[str, str] = {}  # map files the user added, by name: an evaluation may name them


class ReportBody(StrictBody):
    job_id: Name
    worker: Name
    events: Annotated[list[dict], Field(max_length=MAX_EVENTS)] = []
    log: Annotated[str, Field(max_length=32_000)] = ""


class ReportAnswer(BaseModel):
    cancel: bool  # cancelled from the page: stop the job and finish it as cancelled


class FinishBody(StrictBody):
    job_id: Name
    worker: Name
    status: Literal["done", "failed", "cancelled", "interrupted"]  # interrupted: the worker stopped
    error: Annotated[str, Field(max_length=2000)] | None = None
    output: dict | None = None  # what an eval or DART-estimate command printed (--json)


def router(remote: WorkerJobs, auth) -> APIRouter:
    r = APIRouter(dependencies=[auth])

    @r.post("/api/workers/claim", response_model=Claim)
    def claim(body: ClaimBody):
        job = remote.claim(body.worker, tuple(body.kinds))
        if job is None:
            return Claim(job=None)
        return {"job": job_json(job), "episodes": [e.to_json() for e in remote.episodes_for(job)],
                "maps": remote.maps_for(job)}

    @r.post("/api/workers/report", response_model=ReportAnswer)
    def report(body: ReportBody):
        return ReportAnswer(cancel=remote.report(body.job_id, body.worker, body.events, body.log))

    @r.put("/api/workers/checkpoint", status_code=204)
    async def checkpoint(request: Request, job_id: str, worker: str):
        """The trained checkpoint (the body is the file), checked as any upload; it is
        listed when the job is reported done."""
        part, final = remote.checkpoint_part(job_id, worker)
        await receive_checkpoint(request, part, final, f"{job_id}'s checkpoint")

    @r.post("/api/workers/finish", response_model=JobOut)
    def finish(body: FinishBody):
        return job_json(remote.finish(body.job_id, body.worker, body.status, body.error, body.output))

    @r.post("/api/jobs/{job_id}/retry", response_model=JobOut)
    def retry(job_id: str):
        """A new job with the parameters of one that failed, was cancelled or interrupted."""
        return job_json(remote.retry(job_id))

    return r
