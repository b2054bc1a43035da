"""Task rules of the paper's Table I, computed from the map's regions and doors.

Each task is a time limit plus a list of rules; a rule looks at the robot after a step and
may end the episode (success or a failure reason) or ask for a reroute (the second chance:
the robot is moved back to free space after its first collision).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from sim.mapfile import Region
from sim.world import World


@dataclass
class StepContext:
    """What the rules see after one step."""

    world: World
    x: float
    y: float
    t: float
    region: Region | None  # region holding the robot centre, None on a boundary or wall
    start_region: Region | None
    collided: bool
    collisions: int


@dataclass(frozen=True)
class Verdict:
    done: bool = False
    success: bool = False
    failure_reason: str | None = None
    reroute: bool = False


CONTINUE = Verdict()
SUCCESS = Verdict(done=True, success=True)


def fail(reason: str) -> Verdict:
    return Verdict(done=True, failure_reason=reason)


class Rule:
    def reset(self, world: World, x: float, y: float, start_region: Region | None) -> None:
        """Called at the episode's start; most rules keep no state."""

    def check(self, ctx: StepContext) -> Verdict:
        raise NotImplementedError


@dataclass
class Collisions(Rule):
    """Collisions beyond `forgiven` end the episode; forgiven ones reroute the robot."""

    forgiven: int = 0

    def check(self, ctx):
        if not ctx.collided:
            return CONTINUE
        if ctx.collisions <= self.forgiven:
            return Verdict(reroute=True)
        return fail("collision" if self.forgiven == 0 else "second_collision")


@dataclass
class NeverEnter(Rule):
    kind: str
    reason: str

    def check(self, ctx):
        return fail(self.reason) if ctx.region and ctx.region.kind == self.kind else CONTINUE


@dataclass
class StayInStartRegion(Rule):
    reason: str

    def check(self, ctx):
        left = ctx.region is not None and ctx.region is not ctx.start_region
        return fail(self.reason) if left else CONTINUE


@dataclass
class Reach(Rule):
    kind: str

    def check(self, ctx):
        return SUCCESS if ctx.region and ctx.region.kind == self.kind else CONTINUE


@dataclass
class PassNearestClassrooms(Rule):
    """Fails once the robot has driven past the doors of the `count` classrooms nearest
    (straight-line distance to the door's centre) to its start without entering one.

    Passing a door: being abreast of it in the hallway (within its width along the door
    line, at most `reach` metres out), then `beyond` metres past either jamb.
    """

    count: int = 2
    reach: float = 4.0
    beyond: float = 1.0
    _doors: list = field(default_factory=list)
    _abreast: list = field(default_factory=list)
    _passed: list = field(default_factory=list)

    def reset(self, world, x, y, start_region):
        rooms = [r for r in world.regions if r.kind == "classroom" and r.door]
        rooms.sort(key=lambda r: math.dist((x, y), r.door.center))
        self._doors = [_door_frame(r) for r in rooms[: self.count]]
        self._abreast = [False] * len(self._doors)
        self._passed = [False] * len(self._doors)

    def check(self, ctx):
        if not self._doors or ctx.region is None or ctx.region.kind != "hallway":
            return CONTINUE
        for i, (cx, cy, tx, ty, nx, ny, half) in enumerate(self._doors):
            along = (ctx.x - cx) * tx + (ctx.y - cy) * ty
            out = (ctx.x - cx) * nx + (ctx.y - cy) * ny
            if abs(along) <= half and 0.0 < out <= self.reach:
                self._abreast[i] = True
            elif self._abreast[i] and abs(along) > half + self.beyond:
                self._passed[i] = True
        return fail("passed_two_classrooms") if all(self._passed) else CONTINUE


def _door_frame(room: Region):
    """Door centre, unit tangent, unit normal pointing out of the room, half width."""
    cx, cy = room.door.center
    nx, ny = room.door_inward()
    return cx, cy, -ny, nx, -nx, -ny, room.door.width / 2


@dataclass(frozen=True)
class TaskRules:
    time_limit: float  # s
    succeed_at_time_limit: bool  # traverse tasks succeed by lasting
    make_rules: Callable[[], list[Rule]]  # fresh rule objects per episode (some keep state)


TASK_RULES: dict[str, TaskRules] = {
    "traverse_hallway": TaskRules(60.0, True, lambda: [
        Collisions(forgiven=0), NeverEnter("classroom", "entered_classroom")]),
    "traverse_classroom": TaskRules(30.0, True, lambda: [
        Collisions(forgiven=1), StayInStartRegion("left_classroom")]),
    "to_classroom": TaskRules(120.0, False, lambda: [
        Collisions(forgiven=0), Reach("classroom"), PassNearestClassrooms(count=2)]),
    "to_hallway": TaskRules(60.0, False, lambda: [
        Collisions(forgiven=1), Reach("hallway")]),
}


class TaskMonitor:
    """Applies one task's rules over an episode."""

    def __init__(self, task: str):
        self.spec = TASK_RULES[task]
        self.rules: list[Rule] = self.spec.make_rules()

    def reset(self, world: World, x: float, y: float, start_region: Region | None) -> None:
        for r in self.rules:
            r.reset(world, x, y, start_region)

    def check(self, ctx: StepContext) -> Verdict:
        reroute = False
        for rule in self.rules:
            v = rule.check(ctx)
            if v.done:
                return v
            reroute |= v.reroute
        if ctx.t >= self.spec.time_limit - 1e-9:
            return SUCCESS if self.spec.succeed_at_time_limit else fail("timeout")
        return Verdict(reroute=reroute)
