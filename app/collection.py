"""Collecting expert demonstrations over floors: the service `smil collect`, `smil dart`
and `smil experiment table2` share. Each floor's demonstrations drive many robots at a
time (app/expert_recording.py); a collection cut short is set aside here before it is
collected again."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Mapping
from pathlib import Path

from tqdm import tqdm

from app.dart_noise import DartSettings
from app.episode_ops import Delete
from app.expert_recording import Demo, record_demos
from sim.clutter import Arrangement
from sim.floors import load_floors, parse_floor_spec
from sim.tasks import TASK_INDEX
from storage.datadir import DataDir

ARRANGEMENTS = 8  # of a floor's loose obstacles per collection, with clutter random

# how many runs of each task: the same number for every task, or one each
PerTask = int | Mapping[str, int]


def count_of(episodes: PerTask, task: str) -> int:
    return episodes if isinstance(episodes, int) else episodes[task]


def arrangement(seed: int, j: int, clutter: str) -> Arrangement | None:
    """The clutter arrangement the j-th run of a task on a floor drives among (sim/clutter.py):
    one of ARRANGEMENTS per collection, shared by the j-th runs of every task; None for the
    floor's own clutter."""
    if clutter == "fixed":
        return None
    return Arrangement.of_kind(seed + j % ARRANGEMENTS, clutter)


def spread_runs(floors: int, episodes: PerTask, tasks, seed: int, clutter: str,
                rounds_before: int = 0, doors: str = "square") -> list[list[Demo]]:
    """The runs of each floor: run k of a task on floor (rounds_before × count + k) mod
    `floors`, its seed seed + 1000 * task index + k, among the clutter `arrangement`
    (seed, k // floors). `rounds_before`: rounds of as many runs that came before (HG-DAgger's
    earlier iterations), so that a round goes on at the floor where they stopped and fewer
    runs than floors reach every floor over the rounds, not the first ones each time.
    `doors`: how their experts take doors (sim/tasks.DOOR_RULES)."""
    runs: list[list[Demo]] = [[] for _ in range(floors)]
    for task in tasks:
        count = count_of(episodes, task)
        for k in range(count):
            runs[(rounds_before * count + k) % floors].append(
                Demo(task, seed + 1000 * TASK_INDEX[task] + k, arrangement(seed, k // floors, clutter),
                     doors))
    return runs


def collect_episodes(data: DataDir, floors: list, episodes: PerTask, tasks, settings: DartSettings,
                     seed: int = 0, size: tuple[int, int] = (320, 240), appearance: str = "fixed",
                     log=sys.stderr, desc: str = "collect", starts: str = "table1",
                     clutter: str = "fixed", doors: str = "square") -> dict[str, int]:
    """`episodes` expert episodes per task (or a count for each task), spread over the floors
    (`spread_runs`), each floor's driven many robots at a time (app/expert_recording.py);
    their outcomes counted. With `clutter` random, each drives among an `arrangement` of its
    floor's loose obstacles."""
    demos = spread_runs(len(floors), episodes, tasks, seed, clutter, doors=doors)
    outcomes: dict[str, int] = {}
    with tqdm(total=sum(map(len, demos)), desc=desc, unit="episode", file=log,
              disable=None) as bar:
        def count(ep) -> None:
            outcomes[ep.outcome] = outcomes.get(ep.outcome, 0) + 1
            bar.set_postfix_str(f"{ep.task} {ep.outcome} {ep.frames} frames")
            bar.update()

        for spec, floor_demos in zip(floors, demos):
            record_demos(data, spec, floor_demos, settings, size, appearance, on_done=count,
                         starts=starts)
    return outcomes


def noise_settings(noise: tuple[float, float]) -> DartSettings:
    """Executed-noise standard deviations (steering, throttle) as DART settings."""
    sx, sy = noise
    return DartSettings(enabled=any(noise), sigma=((sx * sx, 0.0), (0.0, sy * sy)))


def load_spec(spec: str, cache: Path, log=sys.stderr) -> list:
    """A SPEC's floors with a bar, those not yet generated made in parallel and kept in
    `cache` (sim/floors.load_floors)."""
    floors = parse_floor_spec(spec)
    with tqdm(total=len(floors), desc="floors", unit="floor", file=log,
              disable=None if len(floors) > 1 else True) as bar:
        return load_floors(floors, cache, on_loaded=lambda _f: bar.update())


def set_aside(data: DataDir, episode_ids: Iterable[str], what: str, log=sys.stderr) -> int:
    """Soft-delete (restorable) the episodes an interrupted collection left, so the
    collection starts again whole; how many were set aside."""
    ids = list(episode_ids)
    for eid in ids:
        data.edit(eid, Delete())
    if ids:
        print(f"{what}: {len(ids)} episodes of an unfinished collection set aside (deleted, "
              "restorable)", file=log)
    return len(ids)
