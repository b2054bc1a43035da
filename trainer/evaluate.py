"""Closed-loop evaluation: the policy drives the simulator under the paper's task rules.

Every trial of every task runs at once in one vectorised environment, and each control
step is one batched forward over the robots still driving, so the network, not the
simulator, is what evaluation costs (`smil bench --only trainer.eval`).

What the policy sees. Training images are the recorded JPEGs (320x240 by default; the
checkpoint keeps the size its frames were recorded at, `recorded_camera`) decoded at the
policy's size (`decode_resize`: libjpeg's 1/2, 1/4, 1/8 scaling, a Pillow resize for the
rest). By default evaluation renders a camera twice the policy's size read out in 2x2
blocks (the renderer's `binning`, on its own threads) where the recorded camera is an
exact multiple of the input (cpu-quick's 80x60 is a quarter of 320x240), or renders the
recorded camera and resizes as the cache does: no JPEG round trip. The actions differ
from the exact path's by about 0.001 in steering (tests/trainer/test_evaluate.py);
`exact=True` renders the recorded camera and goes through the JPEG.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sim.actions import Action
from sim.env import VecEnv
from sim.expert import make_expert
from sim.safety_driver import SafetyDriver, SafetySettings
from sim.tasks import TASK_INDEX, TASKS
from sim.trials import TrialResult, run_trials
from sim.world import World
from storage.images import resize
from trainer.runtime import PolicyRuntime

RECORDED_CAMERA = (320, 240)  # smil collect's and the robot's default

Preprocess = Callable[[np.ndarray], np.ndarray]  # (N, H, W, 3) camera -> (N, h, w, 3) input


def recorded_camera(runtime: PolicyRuntime) -> tuple[int, int]:
    """The camera the network's training frames were recorded at, where they were all one
    size (the checkpoint says so since the training views' version 4); else 320 x 240."""
    cameras = runtime.ckpt.metrics.get("cameras") or []
    return tuple(cameras[0]) if len(cameras) == 1 else RECORDED_CAMERA


class PolicyView(NamedTuple):
    """How evaluation shows the policy the world: the camera to render, read out with
    `binning` (sim/render.py), and what turns those frames into the policy's input."""

    camera: tuple[int, int]
    binning: int
    see: Preprocess


def policy_view(runtime: PolicyRuntime, camera: tuple[int, int] | None = None,
                exact: bool = False) -> PolicyView:
    """The camera size to render and how its frames become the policy's input; `camera`:
    the recorded camera to stand for (default: the one the network was trained from)."""
    w, h = runtime.width, runtime.height
    camera = camera or recorded_camera(runtime)
    if exact:  # the runtime's own path: the recorder's JPEG, then the cache's decode
        return PolicyView(camera, 1, lambda obs: np.stack([runtime.preprocess(rgb=o) for o in obs]))
    cw, ch = camera
    factor = cw // w
    if cw % w == 0 and ch % h == 0 and ch // h == factor and factor >= 2:
        return PolicyView((2 * w, 2 * h), 2, _as_is)  # the render's 2x2 blocks are the input
    if (cw, ch) == (w, h):
        return PolicyView(camera, 1, _as_is)
    return PolicyView(camera, 1, lambda obs: np.stack([resize(o, w, h) for o in obs]))


def _as_is(obs: np.ndarray) -> np.ndarray:
    return obs


def _trial_plan(tasks, trials: int, seed: int) -> tuple[list[str], list[int], np.ndarray]:
    """Each trial's task, seed (seed, seed + 1, ... per task) and task index, task by task."""
    task_of = [t for t in tasks for _ in range(trials)]
    seeds = [seed + k for _ in tasks for k in range(trials)]
    return task_of, seeds, np.array([TASK_INDEX[t] for t in task_of], dtype=np.int64)


def evaluate(runtime: PolicyRuntime, world: World, trials: int, seed: int = 0,
             tasks: tuple[str, ...] = TASKS, camera: tuple[int, int] | None = None,
             on_done: Callable[[TrialResult], None] | None = None,
             exact: bool = False) -> list[TrialResult]:
    """`trials` seeded starts per task (seeds seed, seed + 1, ...), all driven at once;
    the results in task order, then seed order."""
    task_of, seeds, task_idx = _trial_plan(tasks, trials, seed)
    view = policy_view(runtime, camera, exact)
    act = policy_actions(runtime, view.see, task_idx)
    return run_trials(world, task_of, seeds, act, view.camera, on_done, view.binning)


def policy_actions(runtime: PolicyRuntime, see: Preprocess, task_idx: np.ndarray
                   ) -> Callable[[VecEnv, np.ndarray], np.ndarray]:
    """`run_trials`' driver: one batched forward over the robots still driving (a finished
    robot's action is ignored; its row is zero)."""

    def act(env: VecEnv, obs: np.ndarray) -> np.ndarray:
        actions = np.zeros((env.n, 2))
        live = np.flatnonzero(~env.done)
        if len(live) == env.n:  # no copy of the batch while every robot still drives
            actions[:] = runtime.act_batch(see(obs), task_idx)
        elif len(live):
            actions[live] = runtime.act_batch(see(obs[live]), task_idx[live])
        return actions

    return act


@dataclass
class SafetyRecord:
    """One trial under a safety driver: how often and how long it took over."""

    interventions: int = 0
    steps: int = 0
    intervened_steps: int = 0
    distance_m: float = 0.0
    duration_s: float = 0.0


def evaluate_with_safety_driver(runtime: PolicyRuntime, world: World, trials: int, seed: int = 0,
                                tasks: tuple[str, ...] = TASKS,
                                camera: tuple[int, int] | None = None,
                                on_done: Callable[[TrialResult], None] | None = None,
                                settings: SafetySettings | None = None,
                                ) -> tuple[list[TrialResult], list[SafetyRecord]]:
    """As `evaluate`, with the scripted expert watching every robot and taking over where
    the policy goes wrong (sim/safety_driver.py): the rates are those of the policy with
    its safety driver, and each trial's record says how much the driver did."""
    task_of, seeds, task_idx = _trial_plan(tasks, trials, seed)
    view = policy_view(runtime, camera)
    drivers: list[SafetyDriver] = []
    records = [SafetyRecord() for _ in task_of]
    last = np.zeros((len(task_of), 3))

    def act(env, obs):
        if not drivers:  # built on the first step, from the reset poses
            for i, (task, s) in enumerate(zip(task_of, seeds)):
                expert = make_expert(world, task, s)
                expert.reset(tuple(env.poses[i]))
                drivers.append(SafetyDriver(world, expert, env.dt, settings or SafetySettings()))
            last[:] = env.poses
        actions = np.zeros((env.n, 2))
        live = np.flatnonzero(~env.done)
        if len(live):
            proposed = runtime.act_batch(view.see(obs[live]), task_idx[live])
            for i, (steer, throttle) in zip(live, proposed):
                r = records[i]
                r.distance_m += math.dist(env.poses[i, :2], last[i, :2])
                action, intervening = drivers[i].decide(tuple(env.poses[i]),
                                                        Action(float(steer), float(throttle)))
                actions[i] = (action.steering, action.throttle)
                r.steps += 1
                r.intervened_steps += intervening
                r.interventions = drivers[i].interventions
                r.duration_s = r.steps * env.dt
        last[:] = env.poses
        return actions

    return run_trials(world, task_of, seeds, act, view.camera, on_done, view.binning), records


def safety_summary(records: list[SafetyRecord]) -> dict:
    """Interventions per minute, mean time and distance between them, and the policy's share
    of the steps, over the trials. With no intervention the means are the whole time and
    distance driven (at least that much between interventions)."""
    n = sum(r.interventions for r in records)
    minutes = sum(r.duration_s for r in records) / 60
    distance = sum(r.distance_m for r in records)
    steps = sum(r.steps for r in records)
    return {"interventions": n, "interventions_per_minute": round(n / minutes, 3) if minutes else 0.0,
            "mean_time_between_s": round(60 * minutes / max(n, 1), 2),
            "mean_distance_between_m": round(distance / max(n, 1), 2),
            "autonomy": round(1 - sum(r.intervened_steps for r in records) / steps, 4) if steps else None}
