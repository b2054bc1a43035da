"""Closed-loop evaluation: the policy drives the simulator under the paper's task rules,
many trials at once (vectorised environment, batched inference)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import simplejpeg

from sim.tasks import TASK_INDEX, TASKS
from sim.trials import TrialResult, run_trials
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
        task_idx = np.full(trials, TASK_INDEX[task])

        def act(_env, obs, task_idx=task_idx):
            x = np.stack([decode_resize(simplejpeg.encode_jpeg(o, JPEG_QUALITY), runtime.width,
                                        runtime.height) for o in obs])
            return [tuple(a) for a in runtime.act_batch(x, task_idx)]

        results += run_trials(world, task, [seed + k for k in range(trials)], act, camera, on_done)
    return results
