"""DART from the page: the settings and Σ in use, the history of iterations, estimating Σ
for the next iteration as a job, and applying an estimate once the user has seen it."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException
from pydantic import Field

from app.api_models import DartOut, JobOut
from app.control_loop import ControlLoop
from app.dart_iterations import from_estimate, record_iteration, settings_for
from app.dart_noise import MAX_ALPHA, MAX_VARIANCE, DartSettings
from app.http_edge import Name, Seed, StrictBody
from app.jobs import JobRunner
from app.routes.jobs import submit
from storage.schema import MAX_DART_ITERATION

Variance = Annotated[float, Field(ge=-MAX_VARIANCE, le=MAX_VARIANCE)]
Alpha = Annotated[float, Field(ge=0.0, le=MAX_ALPHA)]


class DartBody(StrictBody):
    enabled: bool | None = None
    alpha: Alpha | None = None
    iteration: int | None = Field(default=None, ge=0, le=MAX_DART_ITERATION)
    sigma: Annotated[list[Annotated[list[Variance], Field(min_length=2, max_length=2)]],
                     Field(min_length=2, max_length=2)] | None = None
    seed: Seed | None = None


class EstimateBody(StrictBody):
    checkpoint_id: Name | None = None  # default: the deployed policy, else the latest checkpoint
    alpha: Alpha | None = None  # default: the panel's α


class ApplyBody(StrictBody):
    job_id: Name


def dart_json(loop: ControlLoop, runner: JobRunner) -> dict:
    s = loop.dart.settings
    history = [{"iteration": it.iteration, "alpha": it.alpha, "horizon": it.horizon,
                "sigma_hat": it.sigma_hat, "sigma_alpha": it.sigma_alpha,
                "checkpoint_id": it.checkpoint_id, "samples": it.samples,
                "episodes": len(it.episodes)} for it in runner.data.catalog.dart_iterations()]
    dagger = [it.model_dump(exclude={"id", "created_at"})
              for it in runner.data.catalog.dagger_iterations()]
    return {"enabled": s.enabled, "alpha": s.alpha, "iteration": s.iteration,
            "sigma": [list(r) for r in s.sigma], "history": history, "dagger": dagger}


def router(loop: ControlLoop, runner: JobRunner, auth, driver) -> APIRouter:
    r = APIRouter(dependencies=[auth])
    catalog = runner.data.catalog

    @r.get("/api/dart", response_model=DartOut)
    def get_dart():
        return dart_json(loop, runner)

    @r.put("/api/dart", response_model=DartOut, dependencies=[driver])
    def put_dart(body: DartBody):
        cur = loop.dart.settings
        sigma = cur.sigma if body.sigma is None else tuple(tuple(r) for r in body.sigma)
        new = DartSettings(enabled=cur.enabled if body.enabled is None else body.enabled,
                           alpha=cur.alpha if body.alpha is None else body.alpha,
                           iteration=cur.iteration if body.iteration is None else body.iteration,
                           sigma=sigma)
        loop.dart.configure(new, body.seed)  # DartSettingsError: a 422 naming the field
        return dart_json(loop, runner)

    @r.post("/api/dart/estimate", response_model=JobOut)
    def estimate(body: EstimateBody | None = None):
        body = body or EstimateBody()
        ckpt_id = body.checkpoint_id
        if ckpt_id is None and loop.policy.current is not None:
            ckpt_id = loop.policy.current.checkpoint_id
        if ckpt_id is None:
            listed = catalog.checkpoints()
            if not listed:
                raise HTTPException(409, "no checkpoint to estimate with: train one first")
            ckpt_id = listed[-1].id
        alpha = loop.dart.settings.alpha if body.alpha is None else body.alpha
        return submit(runner, "dart_estimate", {"checkpoint_id": ckpt_id, "alpha": alpha})

    @r.post("/api/dart/apply", response_model=DartOut, dependencies=[driver])
    def apply(body: ApplyBody):
        """Record the estimate as the next iteration and collect with its Σ_α from now on."""
        job = catalog.job(body.job_id)
        if job.kind != "dart_estimate" or job.status != "done" or not job.result:
            raise HTTPException(409, f"job {body.job_id} is not a finished DART estimate")
        it = job.result["next_iteration"]
        record_iteration(runner.data, from_estimate(it, job.result, job.checkpoint_id))  # 409 if on record
        loop.dart.configure(settings_for(runner.data, it))
        return dart_json(loop, runner)

    return r
