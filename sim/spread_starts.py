"""Starts spread over a goal task's start region, for collecting demonstrations only.

The Table I starts (the map's `starts`, jittered) put a to_classroom robot about 15 m
before the first door and a to_hallway robot in the corner farthest from its door, so an
episode of 800 frames holds one turn of about 40: a policy trained on 100 generated floors
learned to follow the hallway past the doors and reached the classroom in a fifth of the
trials even on the floors it was trained on (docs/results.md). `spread` starts anywhere
in the start region's kind (a hallway for to_classroom, a classroom for to_hallway),
heading roughly along the expert's way from there, so episodes turn into and out of doors
from many distances and angles. Evaluation always uses the Table I starts.
"""

from __future__ import annotations

import math

import numpy as np

from sim.env import START_CLEARANCE, start_pose
from sim.expert import LOOKAHEAD, make_expert
from sim.planner import descend, grid_for
from sim.tasks import STARTS, Starts  # noqa: F401 - where the choice is named
from sim.world import World

SPREAD_TASKS = ("to_classroom", "to_hallway")  # the traverse tasks keep the map's starts
HEADING_JITTER = 0.6  # rad either side of the expert's way
SPREAD_CLEARANCE = START_CLEARANCE + 0.15  # m: not pressed against furniture at the start
MAX_WAY = 10.0  # m (clearance-weighted) from the goal: a start farther off is mostly hallway


def collection_start(world: World, task: str, seed: int, starts: str = "table1"
                     ) -> tuple[float, float, float]:
    """Where a demonstration of `task` starts: the map's jittered Table I start, or with
    `spread` (goal tasks only) a seeded pose anywhere in the start region's kind; `mixed`
    spreads the odd seeds and keeps Table I's for the even ones, so the demonstrations
    show both when to turn from the far start and how to turn in from anywhere near."""
    if starts not in STARTS:
        raise ValueError(f"unknown starts {starts!r}; expected one of {', '.join(STARTS)}")
    if starts == "table1" or task not in SPREAD_TASKS or (starts == "mixed" and seed % 2 == 0):
        return start_pose(world, task, seed)
    return spread_start(world, task, seed)


def spread_start(world: World, task: str, seed: int) -> tuple[float, float, float]:
    """A free pose in a region of the kind the task starts in, from which the expert can
    reach the goal within MAX_WAY, heading along its way there (± HEADING_JITTER). Falls
    back to the Table I start on a map that offers none."""
    rng = np.random.default_rng(seed)
    listed = world.spec.starts[task][0]
    kind = world.region_at(listed[0], listed[1]).kind
    grid = grid_for(world)
    ids = [i for i, r in enumerate(world.regions) if r.kind == kind]
    rows, cols = np.nonzero(grid.region_mask(ids) & (grid.clearance >= SPREAD_CLEARANCE))
    for _ in range(60 if len(rows) else 0):
        k = int(rng.integers(len(rows)))
        x, y = grid.centre(int(rows[k]), int(cols[k]))
        pose = (x, y, float(rng.uniform(-math.pi, math.pi)))
        way = _way(world, task, pose, seed)
        if way is None:
            continue
        pose = (x, y, float(math.remainder(way + rng.uniform(-HEADING_JITTER, HEADING_JITTER),
                                           2 * math.pi)))
        if _way(world, task, pose, seed) is not None:  # the goal chosen from this heading
            return pose
    return start_pose(world, task, seed)


def _way(world: World, task: str, pose, seed: int) -> float | None:
    """The heading of the expert's path a lookahead ahead of the pose; None where the
    expert has no way to its goal, is farther than MAX_WAY from it, or is at it already."""
    expert = make_expert(world, task, seed)
    expert.reset(pose)
    if not expert.reachable or expert.field is None:
        return None
    grid = expert.grid
    r, c = grid.cell(pose[0], pose[1])
    if not expert.field[r, c] <= MAX_WAY:
        return None
    path = descend(expert.field, r, c, int(LOOKAHEAD / grid.res) + 1)
    if len(path) < 3:
        return None
    tx, ty = grid.centre(int(path[-1][0]), int(path[-1][1]))
    return math.atan2(ty - pose[1], tx - pose[0])
