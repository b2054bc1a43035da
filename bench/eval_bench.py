"""Closed-loop evaluation against the batched forward alone: what a control step of many
robots costs (render, preprocessing, the forward, physics and task rules) over what its
forward costs on a ready batch. Goal: at least 0.8, the network being the cost."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from bench import Benchmark, Result
from sim.env import VecEnv, as_world
from sim.mapfile import load_map
from sim.tasks import ENVIRONMENTS, TASK_INDEX, TASKS
from storage.training_view import Selection, training_view
from trainer.config import make_config
from trainer.ensemble import train_members
from trainer.evaluate import RECORDED_CAMERA, policy_actions, policy_view
from trainer.runtime import PolicyRuntime

ROBOTS = 200  # the experiment's four tasks of 50 trials
STEPS = 60


# (input, camera rendered, exact, members): the preset's network from the default 320 x 240
# camera (fast and exact paths); the 160 x 120 network of a 160 x 120 collection
# (docs/results.md, "The network's input at 160 x 120"), rendered at its own size as the
# experiment drives it; and what `smil experiment table2 --recipe published` evaluates: an
# ensemble of three of the preset's networks driven from its 160 x 120 camera
CASES = [(None, RECORDED_CAMERA, False, 1), (None, RECORDED_CAMERA, True, 1),
         ((160, 120), (160, 120), False, 1), (None, (160, 120), False, 3)]


def bench_eval() -> list[Result]:
    from bench.trainer_bench import _data

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        data = _data(Path(tmp), per_task=64)
        world = as_world(load_map("floor1"))
        runtimes: dict = {}  # one network per input size, whichever camera drives it
        for size, camera, exact, members in CASES:
            if (size, members) not in runtimes:
                cfg = make_config("smil", "cpu-quick", epochs=1, input_size=size, members=members)
                view = training_view(data, Selection(), cfg.input_size, ENVIRONMENTS, 0.15, 0)
                ckpt = train_members(view, cfg, Path(tmp) / f"p{len(runtimes)}.ckpt",
                                     progress=False, max_steps=1).checkpoint
                runtimes[size, members] = PolicyRuntime.load(ckpt)
            rt = runtimes[size, members]
            step_s, forward_s = _rates(rt, world, camera, exact)
            w, h = rt.width, rt.height
            what = [f"input {w}x{h}"] if size is not None else []
            what += [f"camera {camera[0]}x{camera[1]}"] if camera != RECORDED_CAMERA else []
            what += [f"ensemble of {members}"] if members > 1 else []
            out.append(Result(f"trainer.eval step of {ROBOTS} robots ({'exact' if exact else 'fast'} "
                              f"camera{''.join(', ' + part for part in what)})",
                              ROBOTS / step_s, ROBOTS / forward_s, "robot-steps/s",
                              "the batched forward alone on a ready batch",
                              target=">= 0.8" if not exact else None,
                              details={"step_ms": round(1e3 * step_s, 2),
                                       "forward_ms": round(1e3 * forward_s, 2),
                                       "threads": torch.get_num_threads(),
                                       "input": [w, h], "camera": list(camera),
                                       "members": members}))
    return out


def _rates(rt: PolicyRuntime, world, camera: tuple[int, int], exact: bool) -> tuple[float, float]:
    """Seconds per control step of ROBOTS robots kept driving (a finished one starts its
    next trial; evaluation's own driver, trainer/evaluate.py), and per forward of the same
    batch; interleaved, medians of five blocks."""
    view = policy_view(rt, camera, exact)
    tasks = [TASKS[i % len(TASKS)] for i in range(ROBOTS)]
    task_idx = np.array([TASK_INDEX[t] for t in tasks])
    env = VecEnv(world, ROBOTS, *view.camera, binning=view.binning)
    act = policy_actions(rt, view.see, task_idx)
    obs = env.reset(tasks, list(range(ROBOTS)))
    ready = view.see(obs).copy()
    restarts = ROBOTS
    steps, forwards = [], []
    for _ in range(6):
        t = time.perf_counter()
        for _step in range(STEPS // 6):
            obs, infos = env.step(act(env, obs))
            for i, info in enumerate(infos):
                if info.done:
                    env.reset_one(i, tasks[i], restarts)
                    restarts += 1
        steps.append((time.perf_counter() - t) / (STEPS // 6))
        t = time.perf_counter()
        for _step in range(STEPS // 6):
            rt.act_batch(ready, task_idx)
        forwards.append((time.perf_counter() - t) / (STEPS // 6))
    return float(np.median(steps[1:])), float(np.median(forwards[1:]))  # block 0 warms up


BENCHMARKS = [Benchmark("trainer.eval", bench_eval)]
