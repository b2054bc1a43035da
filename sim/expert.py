"""The scripted expert: the supervisor for automatic demonstrations and for DART.

It knows the map. Each task picks goals from the regions and doors (so any valid map
works) and the same follower drives to them: it looks ahead along the descent of a
cost-to-go field and slows for turns and near obstacles.
"""

from __future__ import annotations

import math

import numpy as np

from sim.actions import MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED, STOP, Action
from sim.dynamics import wrap_angle
from sim.mapfile import Region
from sim.planner import Grid, descend, grid_for
from sim.tasks import DOOR_RULES
from sim.world import World, per_world

CRUISE_SPEED = 0.42  # m/s
TURN_GAIN = 2.5  # rad/s of turn rate per rad of heading error
MAX_TURN_RATE = 2.2  # rad/s
LOOKAHEAD = 0.8  # m along the path
FAR_LOOKAHEAD = 1.8  # m: how far ahead the follower looks for the next bend
# To a classroom: down the middle of the hallway, as a person drives it, and off it only
# this close to the door. The shortest way instead drifts across the hallway towards a
# door still 15 m away, which no camera image explains: a policy learns a drift to one
# side that hits the wall on a floor whose door is elsewhere (docs/results.md, issue 13).
CENTRE_PENALTY = 3.0  # extra cost per metre travelled, per metre off the middle line
DOOR_APPROACH = 2.5  # m from the door's centre where the middle line no longer matters
# Through a door square to it, as a person drives: within DOOR_APPROACH of the door the way
# is drawn to the door's axis (the line across the opening through its centre), so the robot
# crosses the door line near the middle of the opening, heading through it. The shortest
# way cuts the corner, 0.1 to 0.2 m from the near frame, where a policy a little early in
# its turn hits it (docs/results.md, issue 13: "Doors taken square").
AXIS_PENALTY = 6.0  # extra cost per metre travelled, per metre off the door's axis
DOOR_EXIT = 1.2  # m: out of a classroom, the axis counts this close to the door (from 2.5 m it
# squeezed between the desks near floor 1's doors: 62 % of to_hallway runs arrived)
# the ways through a classroom's door ("in", "out") each door rule (sim/tasks.DOOR_RULES)
# takes square; the others it takes the shortest way
SQUARE_WAYS: dict[str, frozenset[str]] = {"square": frozenset({"in", "out"}),
                                          "square-in": frozenset({"in"}),
                                          "shortest": frozenset()}
assert tuple(SQUARE_WAYS) == DOOR_RULES  # a new rule says its ways here
GOAL_REACHED = 1.2  # m, for waypoints of the traverse tasks
GOAL_CLEARANCE = 0.6  # m: waypoints are picked among cells at least this far from obstacles


class Follower:
    """Drives along a cost-to-go field."""

    def __init__(self, grid: Grid):
        self.grid = grid

    def act(self, pose, field: np.ndarray) -> Action:
        g = self.grid
        x, y, yaw = pose
        r, c = g.cell(x, y)
        if not np.isfinite(field[r, c]):
            r, c = self._nearest_reachable(field, r, c)
            if r < 0:
                return STOP
        path = descend(field, r, c, 64)
        near = self._point_at(path, (r, c), LOOKAHEAD)
        far = self._point_at(path, (r, c), FAR_LOOKAHEAD)
        err = wrap_angle(math.atan2(near[1] - y, near[0] - x) - yaw)
        bend = wrap_angle(math.atan2(far[1] - y, far[0] - x) - yaw)
        turn = max(-MAX_TURN_RATE, min(MAX_TURN_RATE, TURN_GAIN * err))
        # slow for sharp heading errors (turn in place past ~60 degrees) and coming bends
        v = CRUISE_SPEED * max(0.0, 1.0 - abs(err) / 1.05) * (1.0 - 0.5 * min(1.0, abs(bend) / 1.5))
        clear = float(g.clearance[g.cell(x, y)])
        v *= min(1.0, max(0.35, (clear - 0.2) / 0.4))
        return Action(turn / MAX_ANGULAR_SPEED, v / MAX_LINEAR_SPEED)

    def _point_at(self, path, start, length):
        g = self.grid
        pr, pc = start
        travelled = 0.0
        for r, c in path:
            travelled += g.res * math.hypot(r - pr, c - pc)
            pr, pc = r, c
            if travelled >= length:
                break
        return g.centre(pr, pc)

    def _nearest_reachable(self, field, r, c, radius=6):
        """Closest cell with a finite cost to go (the robot was pushed next to a wall)."""
        ny, nx = field.shape
        best, out = math.inf, (-1, -1)
        for rr in range(max(0, r - radius), min(ny, r + radius + 1)):
            for cc in range(max(0, c - radius), min(nx, c + radius + 1)):
                if np.isfinite(field[rr, cc]):
                    d = (rr - r) ** 2 + (cc - c) ** 2
                    if d < best:
                        best, out = d, (rr, cc)
        return out


class Expert:
    """Base of the per-task experts: `reset(pose)` at the episode's start, then `act(pose)`.

    `reachable` is False when the map gives the task no way to its goal from the start.
    """

    # the way through a classroom's door its routes take ("in", "out"), which the door rule
    # (`doors`, SQUARE_WAYS) takes square or not; None: the rule does not change its routes
    door_way: str | None = None

    def __init__(self, world: World, seed: int | None = None, doors: str = "square"):
        if doors not in DOOR_RULES:
            raise ValueError(f"doors is one of {', '.join(DOOR_RULES)}, got {doors!r}")
        self.world = world
        self.doors = doors
        self.grid = grid_for(world)
        self.follower = Follower(self.grid)
        self.rng = np.random.default_rng(seed)
        self.field: np.ndarray | None = None
        self.reachable = True

    def reset(self, pose) -> None:
        raise NotImplementedError

    def act(self, pose) -> Action:
        if self.field is None:
            return STOP
        return self.follower.act(pose, self.field)

    # helpers shared by the tasks
    def _region_ids(self, pred) -> list[int]:
        return [i for i, r in enumerate(self.world.regions) if pred(r)]

    def _set_goal(self, goal: np.ndarray, allowed: np.ndarray, pose, cost=None) -> None:
        self.field = self.grid.field(goal, allowed, cost)
        self.reachable = bool(np.isfinite(self.field[self.grid.cell(pose[0], pose[1])]))

    def _disk(self, x: float, y: float, radius: float) -> np.ndarray:
        xs, ys = self.grid.centres()
        return (xs - x) ** 2 + (ys - y) ** 2 <= radius * radius

    @property
    def square_doors(self) -> bool:
        """Whether the door rule takes this expert's way through doors square."""
        return self.door_way in SQUARE_WAYS[self.doors]

    def _square_to(self, door, reach: float) -> np.ndarray | float:
        """Extra cost per metre of each cell within `reach` of the door: AXIS_PENALTY per
        metre off its axis (0 elsewhere, and everywhere where the door rule takes the
        expert's way through it the shortest way: SQUARE_WAYS)."""
        if not self.square_doors:
            return 0.0
        cx, cy = door.center
        return AXIS_PENALTY * np.where(self._disk(cx, cy, reach), door.off_axis(*self.grid.centres()), 0.0)

    def _start_region(self, pose) -> Region | None:
        return self.world.region_at(pose[0], pose[1])


class PatrolExpert(Expert):
    """Traverse tasks: keep moving between distant waypoints within the allowed area."""

    def reset(self, pose) -> None:
        self.allowed = self._allowed_area(pose)
        self.goal = None
        self._next_goal(pose)

    def act(self, pose) -> Action:
        if self.goal is not None and math.dist(pose[:2], self.goal) < GOAL_REACHED:
            self._next_goal(pose)
        return super().act(pose)

    def _candidates(self) -> np.ndarray:
        return self.allowed & self.grid.passable & (self.grid.clearance >= GOAL_CLEARANCE)

    def _next_goal(self, pose) -> None:
        g = self.grid
        here = np.zeros_like(self.allowed)
        here[g.cell(pose[0], pose[1])] = True
        reach = g.field(here, self.allowed)  # distances from the robot
        cand = self._candidates() & np.isfinite(reach)
        if not cand.any():
            self.field, self.reachable = None, False
            return
        r, c = self._pick(reach, cand)
        self.goal = g.centre(r, c)
        goal = np.zeros_like(self.allowed)
        goal[r, c] = True
        self._set_goal(goal, self.allowed, pose)

    def _allowed_area(self, pose) -> np.ndarray:
        raise NotImplementedError

    def _pick(self, reach, cand) -> tuple[int, int]:
        raise NotImplementedError


class TraverseHallwayExpert(PatrolExpert):
    """Drive the hallways end to end, never into a classroom."""

    def _allowed_area(self, pose):
        return self.grid.region_mask(self._region_ids(lambda r: r.kind == "hallway"))

    def _pick(self, reach, cand):
        flat = np.where(cand, reach, -1.0)
        return np.unravel_index(int(np.argmax(flat)), flat.shape)


class TraverseClassroomExpert(PatrolExpert):
    """Wander the start classroom between random waypoints at least 2.5 m apart."""

    def _allowed_area(self, pose):
        start = self._start_region(pose)
        ids = [i for i, r in enumerate(self.world.regions) if r is start]
        return self.grid.region_mask(ids)

    def _pick(self, reach, cand):
        far = cand & (reach >= 2.5)
        rows, cols = np.nonzero(far if far.any() else cand)
        k = int(self.rng.integers(len(rows)))
        return int(rows[k]), int(cols[k])


class ToClassroomExpert(Expert):
    """Into the classroom whose door is nearest by path, preferring doors ahead; down the
    middle of the hallway until close to the door."""

    door_way = "in"

    def reset(self, pose) -> None:
        g = self.grid
        best = None
        for room, field in self.door_fields():
            cx, cy = room.door.center
            d = float(field[g.cell(pose[0], pose[1])])
            ahead = math.cos(math.atan2(cy - pose[1], cx - pose[0]) - pose[2])
            score = d + (0.0 if ahead > 0 else 20.0)  # turning round costs
            if np.isfinite(d) and (best is None or score < best[0]):
                best = (score, field)
        if best is None:
            self.field, self.reachable = None, False
        else:
            self.field, self.reachable = best[1], True

    def door_fields(self) -> list[tuple[Region, np.ndarray]]:
        """Each classroom with a door and the cost to go into it from every cell; the
        same for every start, so built once a world and way in (`_DOOR_FIELDS`)."""
        return _DOOR_FIELDS[self.square_doors](self.world)

    def _build_door_fields(self) -> list[tuple[Region, np.ndarray]]:  # a Dijkstra a classroom
        g, fields = self.grid, []
        halls = self._region_ids(lambda r: r.kind == "hallway")
        for i, room in enumerate(self.world.regions):
            if room.kind != "classroom" or room.door is None:
                continue
            cx, cy = room.door.center
            off_middle = np.where(self._disk(cx, cy, DOOR_APPROACH), 0.0, g.hallway_offset)
            fields.append((room, g.field(self._inside(room, i), g.region_mask(halls + [i]),
                                         g.cost + CENTRE_PENALTY * off_middle
                                         + self._square_to(room.door, DOOR_APPROACH))))
        return fields

    def _inside(self, room: Region, index: int) -> np.ndarray:
        """Goal cells: in the room, about a metre past the door."""
        (cx, cy), (nx, ny) = room.door.center, room.door_inward()
        return self._disk(cx + nx * 1.0, cy + ny * 1.0, 0.5) & (self.grid.region == index)


def _first_rule(way: str, square: bool) -> str | None:
    """The first door rule that takes `way` ("in", "out") square (or not); None if none."""
    return next((r for r in DOOR_RULES if (way in SQUARE_WAYS[r]) == square), None)


def _door_fields_for(square_in: bool):
    """The door fields of the rules that take doors in square (or not): they depend on that
    way only, so square and square-in share theirs."""
    rule = _first_rule("in", square_in)
    return per_world(lambda world: ToClassroomExpert(world, doors=rule)._build_door_fields())


_DOOR_FIELDS = {square_in: _door_fields_for(square_in) for square_in in (True, False)}


class ToHallwayExpert(Expert):
    """Out of the start classroom through its door into the hallway."""

    door_way = "out"

    def reset(self, pose) -> None:
        g = self.grid
        room = self._start_region(pose)
        if room is None or room.door is None:
            self.field, self.reachable = None, False
            return
        rid = self.world.regions.index(room)
        halls = self._region_ids(lambda r: r.kind == "hallway")
        cx, cy = room.door.center
        goal = self._disk(cx, cy, 1.6) & g.region_mask(halls)
        square = self._square_to(room.door, DOOR_EXIT)
        self._set_goal(goal, g.region_mask(halls + [rid]), pose, g.cost + square)


EXPERTS: dict[str, type[Expert]] = {
    "traverse_hallway": TraverseHallwayExpert,
    "traverse_classroom": TraverseClassroomExpert,
    "to_classroom": ToClassroomExpert,
    "to_hallway": ToHallwayExpert,
}


def make_expert(world: World, task: str, seed: int | None = None, doors: str = "square") -> Expert:
    return EXPERTS[task](world, seed, doors)


def distinct_door_rules(task: str) -> tuple[str, ...]:
    """One door rule for each route the task's expert can drive: the first rule that takes
    its way through doors square and the first that does not (one rule where no rule
    changes its routes). Driving these is driving every rule."""
    way = EXPERTS[task].door_way
    if way is None:
        return DOOR_RULES[:1]
    return tuple(r for r in (_first_rule(way, True), _first_rule(way, False)) if r)

