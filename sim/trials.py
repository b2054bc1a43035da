"""Run many seeded episodes of a driver in the vectorised simulator and summarise them.

The summary has the contract fields of `smil sim expert --json` and `smil eval --json`:
per task `trials`, `success_rate`, `mean_duration_s`, `std_duration_s`.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim.env import VecEnv
from sim.expert import make_expert
from sim.world import World


@dataclass(frozen=True)
class TrialResult:
    task: str
    seed: int
    success: bool
    failure_reason: str | None
    duration_s: float
    collisions: int
    # the poses it drove through, (N, 3) x, y, yaw (empty where not kept): `smil eval --trace`
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), compare=False, repr=False)


def run_trials(world: World, task: str | list[str], seeds: list[int],
               act: Callable[[VecEnv, np.ndarray | None], list], camera: tuple[int, int] | None = None,
               on_done: Callable[[TrialResult], None] | None = None, binning: int = 1
               ) -> list[TrialResult]:
    """One episode per seed, all at once in a VecEnv, until every one is done. `task` is one
    for all or one per seed. `act` gets the env and its observations (None without a
    camera; read out with `binning`, sim/render.py) and returns one action each (a
    finished robot's is ignored: see env.done)."""
    tasks = [task] * len(seeds) if isinstance(task, str) else list(task)
    env = VecEnv(world, len(seeds), *(camera or (320, 240)), render=camera is not None,
                 binning=binning)
    obs = env.reset(tasks, seeds)
    finished: dict[int, TrialResult] = {}
    while len(finished) < len(seeds):
        obs, infos = env.step(act(env, obs))
        for i, info in enumerate(infos):
            if info.done and i not in finished:
                finished[i] = TrialResult(tasks[i], seeds[i], info.success, info.failure_reason,
                                          info.t, info.collisions, env.trail(i))
                if on_done:
                    on_done(finished[i])
    return [finished[i] for i in range(len(seeds))]


def run_expert_trials(world: World, task: str, trials: int, seed: int = 0,
                      batch: int = 16, on_done: Callable[[TrialResult], None] | None = None,
                      doors: str = "square") -> list[TrialResult]:
    """The scripted expert (taking doors by the rule `doors`, sim/tasks.DOOR_RULES) on
    `trials` starts (seeds seed, seed+1, ...), `batch` at a time."""
    results: list[TrialResult] = []
    for first in range(0, trials, batch):
        seeds = list(range(seed + first, seed + min(trials, first + batch)))
        experts = []

        def act(env: VecEnv, _obs, experts=experts, seeds=seeds):
            if not experts:  # built on the first step, from the reset poses
                for i, s in enumerate(seeds):
                    experts.append(make_expert(world, task, s, doors))
                    experts[-1].reset(tuple(env.poses[i]))
            return [ex.act(tuple(env.poses[i])) for i, ex in enumerate(experts)]

        results += run_trials(world, task, seeds, act, on_done=on_done)
    return results


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (round(max(0.0, centre - half), 4), round(min(1.0, centre + half), 4))


def cluster_interval(counts: dict[tuple, tuple[int, int]], resamples: int = 2000,
                     seed: int = 0) -> tuple[float, float] | None:
    """A 95 % interval of a pooled success rate that treats floors and training runs, not
    trials, as the independent units: `counts` maps (floor, training seed) to (successes,
    trials); floors and seeds are each resampled with replacement (a two-way cluster
    bootstrap) and the pooled rate's 2.5 and 97.5 percentiles returned. Trials on one floor
    tend to end alike, so this is the interval to quote for a claim about floors; None
    with one floor and one seed, where there is nothing to resample."""
    floors = sorted({f for f, _ in counts}, key=str)
    seeds = sorted({s for _, s in counts}, key=str)
    if len(floors) * len(seeds) < 2:
        return None
    k = np.array([[counts.get((f, s), (0, 0))[0] for s in seeds] for f in floors], dtype=float)
    n = np.array([[counts.get((f, s), (0, 0))[1] for s in seeds] for f in floors], dtype=float)
    rng = np.random.default_rng(seed)
    fi = rng.integers(len(floors), size=(resamples, len(floors)))
    si = rng.integers(len(seeds), size=(resamples, len(seeds)))
    kf = k[fi].sum(axis=1)  # (resamples, seeds): each draw's floors summed per seed
    nf = n[fi].sum(axis=1)
    ks = np.take_along_axis(kf, si, axis=1).sum(axis=1)
    ns = np.take_along_axis(nf, si, axis=1).sum(axis=1)
    rates = ks / np.maximum(ns, 1)
    lo, hi = np.percentile(rates, [2.5, 97.5])
    return (round(float(lo), 4), round(float(hi), 4))


def summarize(results: list[TrialResult]) -> dict:
    """Per-task summary in the contract's shape, plus the success rate's 95 % Wilson
    interval and a count of failure reasons."""
    out = {}
    for task in dict.fromkeys(r.task for r in results):
        rs = [r for r in results if r.task == task]
        durations = np.array([r.duration_s for r in rs])
        out[task] = {
            "trials": len(rs),
            "success_rate": round(sum(r.success for r in rs) / len(rs), 4),
            "ci95": list(wilson(sum(r.success for r in rs), len(rs))),
            "mean_duration_s": round(float(durations.mean()), 3),
            "std_duration_s": round(float(durations.std()), 3),
            "failures": dict(Counter(r.failure_reason for r in rs if not r.success)),
        }
    return out
