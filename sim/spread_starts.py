"""Starts spread over a goal task's start region, for collecting demonstrations only.

The Table I starts (the map's `starts`, jittered) put a to_classroom robot about 15 m
before the first door and a to_hallway robot in the corner farthest from its door, so an
episode of 800 frames holds one turn of about 40: a policy trained on 100 generated floors
learned to follow the hallway past the doors and reached the classroom in a fifth of the
trials even on the floors it was trained on (docs/results.md). `spread` starts anywhere
in the start region's kind (a hallway for to_classroom, a classroom for to_hallway),
heading roughly along the expert's way from there, so episodes turn into and out of doors
from many distances and angles. `passing` is `mixed` with two changes: a draw from the
seed, not its parity, picks which episodes spread (episode k of a task goes to floor
k mod floors, so with an even count of floors `mixed` gave each floor one kind of start
only), and to_classroom's spread starts, on a floor with a side opening, come from where
the expert's way to the classroom drives past it: a policy trained on `mixed` turned into
a T's side branch instead of going on to the door on floors it was trained on too
(docs/results.md). Evaluation always uses the Table I starts.
"""

from __future__ import annotations

import math

import numpy as np

from sim.env import START_CLEARANCE, start_pose
from sim.expert import LOOKAHEAD, ToClassroomExpert, make_expert
from sim.planner import descend, grid_for
from sim.tasks import STARTS, Starts  # noqa: F401 - where the choice is named
from sim.world import World, per_world

SPREAD_TASKS = ("to_classroom", "to_hallway")  # the traverse tasks keep the map's starts
HEADING_JITTER = 0.6  # rad either side of the expert's way
SPREAD_CLEARANCE = START_CLEARANCE + 0.15  # m: not pressed against furniture at the start
MAX_WAY = 10.0  # m (clearance-weighted) from the goal: a start farther off is mostly hallway
PASS_REACH = 2.5  # m of free space from the way: an opening this close is one driven past
MAX_PASS_WAY = 50.0  # the expert's cost to go (m, weighted off the middle): a start's bound
PASS_LATTICE = 5  # cells between the candidates a floor's passing starts are screened on


def collection_start(world: World, task: str, seed: int, starts: str = "table1"
                     ) -> tuple[float, float, float]:
    """Where a demonstration of `task` starts: the map's jittered Table I start, or with
    `spread` (goal tasks only) a seeded pose anywhere in the start region's kind; `mixed`
    spreads the odd seeds and keeps Table I's for the even ones, so the demonstrations
    show both when to turn from the far start and how to turn in from anywhere near;
    `passing` draws which from the seed and starts to_classroom's spread ones where the
    way drives past a side opening (`passing_start`)."""
    if starts not in STARTS:
        raise ValueError(f"unknown starts {starts!r}; expected one of {', '.join(STARTS)}")
    if starts == "table1" or task not in SPREAD_TASKS or (starts == "mixed" and seed % 2 == 0):
        return start_pose(world, task, seed)
    if starts == "passing":
        if np.random.default_rng([seed, 0x3A1F]).random() < 0.5:
            return start_pose(world, task, seed)
        if task == "to_classroom":
            return passing_start(world, task, seed)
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


def passing_start(world: World, task: str, seed: int) -> tuple[float, float, float]:
    """A hallway pose from which the expert's way to its classroom drives past a side
    opening (another hallway it does not enter, a T's branch), heading along that way
    (± HEADING_JITTER); `spread_start` on a floor that offers none."""
    rng = np.random.default_rng([seed, 0x9A55])
    cells = passing_cells(world)
    grid = grid_for(world)
    for _ in range(20 if len(cells) else 0):
        r, c = cells[int(rng.integers(len(cells)))]
        x, y = grid.centre(int(r), int(c))
        pose = (x, y, float(rng.uniform(-math.pi, math.pi)))
        way = _way(world, task, pose, seed, MAX_PASS_WAY)
        if way is None:
            continue
        pose = (x, y, float(math.remainder(way + rng.uniform(-HEADING_JITTER, HEADING_JITTER),
                                           2 * math.pi)))
        expert = make_expert(world, task, seed)
        expert.reset(pose)  # the door chosen from this heading, and the way to it
        if expert.reachable and expert.field is not None and \
                _passes_opening(world, _path(expert.field, grid, pose)):
            return pose
    return spread_start(world, task, seed)


@per_world
def passing_cells(world: World) -> np.ndarray:
    """(row, col) of the hallway cells, on a lattice, whose way to the nearest classroom
    drives past a side opening; none on a floor without one. Screened once a floor on the
    way to the nearest door (the expert's own choice, which heeds the heading, is checked
    per start)."""
    grid = grid_for(world)
    halls = [i for i, r in enumerate(world.regions) if r.kind == "hallway"]
    fields = ToClassroomExpert(world).door_fields()
    if len(halls) < 2 or not fields:  # one hallway: nothing to drive past
        return np.empty((0, 2), dtype=np.int64)
    lattice = np.zeros_like(grid.passable)
    lattice[::PASS_LATTICE, ::PASS_LATTICE] = True
    nearest = np.argmin(np.stack([f for _, f in fields]), axis=0)
    rows, cols = np.nonzero(lattice & grid.region_mask(halls) & (grid.clearance >= SPREAD_CLEARANCE))
    keep = []
    for r, c in zip(rows.tolist(), cols.tolist()):
        field = fields[int(nearest[r, c])][1]
        if field[r, c] <= MAX_PASS_WAY and _passes_opening(world, descend(field, r, c, _steps(grid))):
            keep.append((r, c))
    return np.array(keep, dtype=np.int64).reshape(-1, 2)


def _passes_opening(world: World, path: np.ndarray) -> bool:
    """Whether a way (grid cells) comes within PASS_REACH of a hallway it never enters,
    from a start farther off than that (one beside the opening drives away from it)."""
    if len(path) == 0:
        return False
    entered = set(np.unique(grid_for(world).region[path[:, 0], path[:, 1]]).tolist())
    return any(near[path[:, 0], path[:, 1]].any() and not near[path[0, 0], path[0, 1]]
               for i, near in _near_hallways(world).items() if i not in entered)


@per_world
def _near_hallways(world: World) -> dict[int, np.ndarray]:
    """Each hallway's index: the cells within PASS_REACH of it through free space (so not
    through a wall); built once a floor."""
    grid = grid_for(world)
    ones = np.ones_like(grid.passable)
    return {i: grid.field(grid.region_mask([i]), ones, np.ones_like(grid.cost)) <= PASS_REACH
            for i, r in enumerate(world.regions) if r.kind == "hallway"}


def _steps(grid) -> int:
    """Enough descent steps for any way up to MAX_PASS_WAY (a cell a step, ≥ a cell's cost)."""
    return int(MAX_PASS_WAY / grid.res) + 1


def _path(field: np.ndarray, grid, pose) -> np.ndarray:
    r, c = grid.cell(pose[0], pose[1])
    return descend(field, r, c, _steps(grid))


def _way(world: World, task: str, pose, seed: int, max_way: float = MAX_WAY) -> float | None:
    """The heading of the expert's path a lookahead ahead of the pose; None where the
    expert has no way to its goal, is farther than `max_way` from it, or is at it already."""
    expert = make_expert(world, task, seed)
    expert.reset(pose)
    if not expert.reachable or expert.field is None:
        return None
    grid = expert.grid
    r, c = grid.cell(pose[0], pose[1])
    if not expert.field[r, c] <= max_way:
        return None
    path = descend(expert.field, r, c, int(LOOKAHEAD / grid.res) + 1)
    if len(path) < 3:
        return None
    tx, ty = grid.centre(int(path[-1][0]), int(path[-1][1]))
    return math.atan2(ty - pose[1], tx - pose[0])
