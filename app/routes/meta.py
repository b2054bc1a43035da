"""`GET /api/meta`: the enumerations the page builds its selectors from (tasks, modes,
variants, presets, robots, floors, job kinds), so adding a task or a variant is one edit in
Python and the page follows."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel

from app.experiment import RECIPES, training_recipe
from app.jobs import JOB_KINDS
from app.robots import ROBOTS
from app.status import MODES
from sim.mapfile import builtin_maps
from sim.tasks import ENVIRONMENTS, TASKS
from trainer.config import BACKBONES, PRESETS, VARIANTS, TrainConfig


class Meta(BaseModel):
    tasks: list[str]  # in index order: key 1 is tasks[0]
    environments: list[str]
    modes: list[str]
    variants: list[str]  # the first is the default
    presets: list[str]  # the first is the default
    backbones: list[str]  # a training's convolutions; each preset names its own
    # the training fields of each `smil experiment table2 --recipe` (epochs, members,
    # steer_weight, flip_tasks, ema): the form fills them in
    train_recipes: dict[str, dict[str, int | float | list[str]]]
    robots: list[str]
    floors: list[str]  # the built-in maps; generated:A-B names generated ones
    job_kinds: list[str]
    robot: str  # the backend this server drives
    jobs_run_on: str  # where a job runs unless it says: "local" (here) or "worker"
    server: str  # this server's name on its local jobs (smil serve --name)


def router(robot_kind: str, auth, jobs_run_on: str = "local", server: str = "") -> APIRouter:
    r = APIRouter(dependencies=[auth])
    meta = Meta(tasks=list(TASKS), environments=list(ENVIRONMENTS), modes=list(MODES),
                variants=list(VARIANTS), robots=list(ROBOTS),
                presets=sorted(PRESETS, key=lambda p: p != TrainConfig.preset),  # default first
                backbones=list(BACKBONES), floors=builtin_maps(),
                train_recipes={name: training_recipe(name) for name in RECIPES},
                job_kinds=list(JOB_KINDS), robot=robot_kind, jobs_run_on=jobs_run_on,
                server=server)

    @r.get("/api/meta", response_model=Meta)
    def get_meta():
        return meta

    return r
