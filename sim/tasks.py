"""Task and environment names with their fixed indices: the one place they are defined.

`trainer` and `app` import these; `storage` records them as plain data.
"""

from __future__ import annotations

import typing
from typing import Literal

from errors import SmilError

TASKS: tuple[str, ...] = (
    "traverse_hallway",
    "traverse_classroom",
    "to_classroom",
    "to_hallway",
)
TASK_INDEX: dict[str, int] = {name: i for i, name in enumerate(TASKS)}

ENVIRONMENTS: tuple[str, ...] = ("hallway", "classroom")

# Where each task starts (paper Table I): the region kind its start poses must lie in.
START_KIND: dict[str, str] = {
    "traverse_hallway": "hallway",
    "traverse_classroom": "classroom",
    "to_classroom": "hallway",
    "to_hallway": "classroom",
}

# Where collection starts the goal tasks: Table I's starts, anywhere in their start region
# near the goal (sim/spread_starts.py), or each for half the episodes (mixed; passing: drawn
# per episode, to_classroom's spread ones driving past a side opening); evaluation always
# uses Table I's.
Starts = Literal["table1", "spread", "mixed", "passing"]
STARTS: tuple[str, ...] = typing.get_args(Starts)

# Where collection finds the loose obstacles: where the map puts them, rearranged for each
# group of episodes (sim/clutter.py), rearranged with the closed doors too (doors), or with
# the closed doors and the classrooms' furniture too (full), or with a pillar added against a
# wall of each classroom (pillars); evaluation always uses the map's.
Clutter = Literal["fixed", "random", "doors", "full", "pillars"]
CLUTTER: tuple[str, ...] = typing.get_args(Clutter)

# How collection sees the floor: as its map says, or each episode with other materials,
# light, fog, colour and camera mounting, a third of the materials recoloured (random),
# every one (wide), or every one in colours drawn from the whole range (any)
# (sim/appearance.py says how far); evaluation always sees the map's.
Appearance = Literal["fixed", "random", "wide", "any"]
APPEARANCE: tuple[str, ...] = typing.get_args(Appearance)

# How the goal tasks' scripted expert takes doors: square to them, crossing near the
# opening's middle (sim/expert.py AXIS_PENALTY), in and out; square into a classroom and the
# shortest way out (square-in); or the shortest way, cutting the near frame's corner (what
# every collection did before the square rule).
DoorRule = Literal["square", "square-in", "shortest"]
DOOR_RULES: tuple[str, ...] = typing.get_args(DoorRule)


class UnknownTask(SmilError, ValueError):
    """A task name that is not one of TASKS."""


def task_index(name: str) -> int:
    """Index of a task name; UnknownTask naming the valid ones otherwise."""
    try:
        return TASK_INDEX[name]
    except KeyError:
        raise UnknownTask(f"unknown task {name!r}; expected one of {', '.join(TASKS)}") from None


def check_task_names(names, what: str) -> tuple[str, ...]:
    """`names` in TASKS' order if each is a task; UnknownTask saying which are not, and
    `what` they were given as (a flag, a field), otherwise."""
    if unknown := [t for t in names if t not in TASK_INDEX]:
        raise UnknownTask(f"{what}: unknown task {', '.join(map(str, unknown))}; expected some "
                          f"of {', '.join(TASKS)}")
    return tuple(t for t in TASKS if t in names)


class UnknownAppearance(SmilError, ValueError):
    """An appearance name that is not one of APPEARANCE."""


def check_appearance(name: str, flag: str = "appearance") -> Appearance:
    """`name` if it is one of APPEARANCE; UnknownAppearance naming the valid ones (and the
    `flag` it came from) otherwise."""
    if name not in APPEARANCE:
        raise UnknownAppearance(f"{flag} must be one of {', '.join(APPEARANCE)}, got {name!r}")
    return name
