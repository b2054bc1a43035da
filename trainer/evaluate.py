"""Closed-loop evaluation: the policy drives the simulator under the paper's task rules,
many trials at once (vectorised environment, batched inference)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import simplejpeg

from sim.env import VecEnv
from sim.tasks import TASK_INDEX, TASKS
from sim.trials import TrialResult
from sim.world import World
from storage.schema import JPEG_QUALITY
from storage.training_view import decode_resize
from trainer.runtime import PolicyRuntime


def evaluate(runtime: PolicyRuntime, world: World, trials: int, seed: int = 0,
             tasks: tuple[str, ...] = TASKS, camera: tuple[int, int] = (320, 240),
             on_done: Callable[[TrialResult], None] | None = None) -> list[TrialResult]:
    """`trials` seeded starts per task; each frame goes through the camera's JPEG and the
    training preprocessing before the policy sees it."""
    results = []
    for task in tasks:
        seeds = [seed + k for k in range(trials)]
        env = VecEnv(world, trials, *camera)
        obs = env.reset(task, seeds)
        task_idx = np.full(trials, TASK_INDEX[task])
        finished: dict[int, TrialResult] = {}
        while len(finished) < trials:
            x = np.stack([decode_resize(simplejpeg.encode_jpeg(o, JPEG_QUALITY), runtime.width,
                                        runtime.height) for o in obs])
            actions = runtime.act_batch(x, task_idx)
            obs, infos = env.step([tuple(a) for a in actions])
            for i, info in enumerate(infos):
                if info.done and i not in finished:
                    finished[i] = TrialResult(task, seeds[i], info.success, info.failure_reason,
                                              info.t, info.collisions)
                    if on_done:
                        on_done(finished[i])
        results += [finished[i] for i in range(trials)]
    return results
