"""Generated floors: `smil-map/1` documents that vary what differs between real buildings.

A floor is a hallway (straight, L-shaped with a second leg at its far end, or T-shaped
with a side branch) with classrooms along its main leg on one or both sides; widths (1.8
to 3.5 m), door positions and widths, room sizes, furniture layouts (rows, clusters,
columns of pillars, empty rooms), hallway clutter and every material come from the seed.
Colours and patterns are drawn independently for each surface from one wide palette, so
no texture or hue tells a hallway from a classroom. Starts follow the paper's Table I:
traverse_hallway at a hallway end, traverse_classroom at each door, to_classroom about
15 m before the first classroom, to_hallway in each room's corner farthest from its door.

`floor_for_seed(seed)` is a pure function of the seed: the same seed gives the same floor.
`generate(seed)` keeps drawing from the seed's own stream until the scripted expert drives
a draw at MIN_SUCCESS or better on every task, under every door rule for the goal tasks
(`check_floor`, each route once), and rejects the others.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass

import numpy as np

from errors import SmilError
from sim.layout import hwall, r3, vwall
from sim.mapfile import PATTERNS, parse_map
from sim.tasks import TASKS

FURNITURE = ("rows", "clusters", "columns", "empty")
MIN_SUCCESS = 0.95
DOOR_CLEAR = 1.6  # m kept free of furniture inside a door, and around the far corner


@dataclass(frozen=True)
class Room:
    id: str
    x0: float
    x1: float
    side: int  # +1: north of the hallway, -1: south
    depth: float
    door: tuple[float, float]  # x from, x to, on the hallway wall


def floor_for_seed(seed: int, attempt: int = 0) -> dict:
    """The floor document for a seed (and a retry number, for rejected draws)."""
    rng = np.random.default_rng([seed, attempt, 0x5111])
    b = _Builder(f"gen-{seed}", rng)
    return b.build()


class _Builder:
    def __init__(self, name: str, rng: np.random.Generator):
        self.name, self.rng = name, rng
        self.materials: dict[str, dict] = {}
        self.walls: list[dict] = []
        self.obstacles: list[dict] = []

    # -- materials: every surface its own draw from one palette -------------------------
    def material(self, name: str, saturation=(0.05, 0.55), value=(0.35, 0.92)) -> str:
        h = self.rng.uniform(0, 1)
        s, v = self.rng.uniform(*saturation), self.rng.uniform(*value)
        rgb = [int(round(255 * c)) for c in colorsys.hsv_to_rgb(h, s, v)]
        self.materials[name] = {"color": rgb, "pattern": str(self.rng.choice(PATTERNS))}
        return name

    # -- layout -----------------------------------------------------------------------------
    def build(self) -> dict:
        rng = self.rng
        self.W = W = round(float(rng.uniform(1.8, 3.5)), 2)
        self.height = round(float(rng.uniform(2.5, 3.2)), 2)  # walls; pillars reach it
        sides = ([1], [-1], [1, -1])[int(rng.integers(3))]
        rooms = self.place_rooms(sides)
        self.L = round(max(r.x1 for r in rooms) + float(rng.uniform(3.0, 8.0)), 2)
        shape = ("straight", "L", "T")[int(rng.integers(3))]
        branch = self.place_branch(shape, rooms)  # may lengthen the hallway (an L's corner)
        L = self.L
        for name in ("hall_wall", "room_wall", "hall_floor", "room_floor", "ceiling", "desk",
                     "chair", "pillar", "bin", "person", "cabinet", "office_door"):
            self.material(name)
        regions = [{"id": "hall", "kind": "hallway", "floor": "hall_floor",
                    "polygon": [[0, 0], [L, 0], [L, W], [0, W]]}]
        self.walls += vwall(0, 0, W, "hall_wall") + vwall(L, 0, W, "hall_wall")
        for side, y in ((-1, 0.0), (1, W)):
            gaps = [r.door for r in rooms if r.side == side]
            if branch is not None and branch[2] == side:
                gaps.append((branch[0], branch[0] + branch[1]))
            self.walls += hwall(y, 0, L, "hall_wall", gaps)
        if branch is not None:
            regions.append(self.branch_hallway(*branch))
        starts = {t: [] for t in TASKS}
        for room in rooms:
            regions.append(self.classroom(room))
            at_door, corner = self.room_starts(room)
            starts["traverse_classroom"].append(at_door)
            starts["to_hallway"].append(corner)
        self.hallway_clutter(rooms, [] if branch is None else [(branch[0], branch[0] + branch[1])])
        mid = W / 2
        starts["traverse_hallway"] = [[1.0, r3(mid), 0.0], [r3(L - 1.0), r3(mid), round(math.pi, 3)]]
        first_door = min(r.door[0] for r in rooms)
        x = max(1.0, first_door - 15.0)  # about 15 m before the first classroom
        starts["to_classroom"] = [[r3(x), r3(mid), 0.0],
                                  [r3(x), r3(mid + 0.25 * (W - 0.8) / 2), 0.0],
                                  [r3(x + 0.8), r3(mid - 0.25 * (W - 0.8) / 2), 0.05]]
        return {"format": "smil-map/1", "name": self.name,
                "description": f"Generated floor: a {L:.0f} m hallway {W:.2f} m wide"
                               f"{'' if branch is None else f' ({shape}-shaped)'}, {len(rooms)} "
                               f"classrooms ({'both sides' if len(sides) == 2 else 'one side'}).",
                "wall_height": self.height, "materials": self.materials,
                "ceiling": "ceiling", "walls": self.walls, "regions": regions,
                "obstacles": self.obstacles, "starts": starts}

    def place_rooms(self, sides: list[int]) -> list[Room]:
        rng, rooms = self.rng, []
        for side in sides:
            x = float(rng.uniform(14.0, 18.0)) if side == sides[0] else float(rng.uniform(14.0, 26.0))
            for _ in range(int(rng.integers(2, 5))):
                width = float(rng.uniform(6.0, 9.5))
                door_w = float(rng.uniform(1.0, 1.6))
                a = x + float(rng.uniform(0.6, width - door_w - 0.6))
                rooms.append(Room(f"C{len(rooms) + 1:02d}", r3(x), r3(x + width), side,
                                  r3(float(rng.uniform(6.0, 9.0))), (r3(a), r3(a + door_w))))
                x += width + float(rng.uniform(0.5, 5.0))
        return rooms

    def place_branch(self, shape: str, rooms: list[Room]):
        """A second hallway leg, (x, width, side, length): at the far end for an L, before
        the side's first classroom for a T; None for a straight hallway."""
        if shape == "straight":
            return None
        rng = self.rng
        width = r3(float(rng.uniform(1.8, 3.0)))
        length = r3(float(rng.uniform(6.0, 14.0)))
        side = int(rng.choice([-1, 1]))
        on_side = [r for r in rooms if r.side == side]
        if shape == "L":
            end = max((r.x1 for r in on_side), default=0.0)
            self.L = round(max(self.L, end + 0.8 + width), 2)
            return (r3(self.L - width), width, side, length)
        first = min((r.x0 for r in on_side), default=self.L - 2.0)
        if first - width - 1.0 < 4.0:
            return None
        return (r3(float(rng.uniform(4.0, first - width - 1.0))), width, side, length)

    def branch_hallway(self, x: float, width: float, side: int, length: float) -> dict:
        edge = self.W if side > 0 else 0.0
        far = edge + side * length
        y0, y1 = sorted((edge, far))
        self.walls += vwall(x, y0, y1, "hall_wall") + vwall(x + width, y0, y1, "hall_wall")
        self.walls += hwall(far, x, x + width, "hall_wall")
        return {"id": "branch", "kind": "hallway", "floor": "hall_floor",
                "polygon": [[x, y0], [r3(x + width), y0], [r3(x + width), r3(y1)], [x, r3(y1)]]}

    def classroom(self, room: Room) -> dict:
        hall_y = self.W if room.side > 0 else 0.0
        far_y = hall_y + room.side * room.depth
        y0, y1 = sorted((hall_y, far_y))
        self.walls += hwall(far_y, room.x0, room.x1, "room_wall")
        self.walls += vwall(room.x0, y0, y1, "room_wall") + vwall(room.x1, y0, y1, "room_wall")
        self.furnish(room, hall_y)
        return {"id": room.id, "kind": "classroom", "floor": "room_floor",
                "polygon": [[room.x0, y0], [room.x1, y0], [room.x1, y1], [room.x0, y1]],
                "door": {"from": [room.door[0], hall_y], "to": [room.door[1], hall_y]}}

    def room_starts(self, room: Room):
        hall_y = self.W if room.side > 0 else 0.0
        s = room.side
        dx = (room.door[0] + room.door[1]) / 2
        at_door = [r3(dx), r3(hall_y + 0.55 * s), round(math.pi / 2 * s, 3)]
        far_x = room.x1 - 0.6 if abs(dx - room.x0) < abs(dx - room.x1) else room.x0 + 0.6
        far_y = hall_y + s * (room.depth - 0.6)
        cx, cy = (room.x0 + room.x1) / 2, hall_y + s * room.depth / 2
        corner = [r3(far_x), r3(far_y), round(math.atan2(cy - far_y, cx - far_x), 3)]
        return at_door, corner

    # -- furniture and clutter, kept off the paths the tasks need ----------------------------
    def furnish(self, room: Room, hall_y: float) -> None:
        rng, s = self.rng, room.side
        door_x = (room.door[0] + room.door[1]) / 2
        keep_clear = [(door_x, hall_y + s * 0.8, DOOR_CLEAR),
                      *[(x, hall_y + s * (room.depth - 0.6), 1.2) for x in (room.x0 + 0.6, room.x1 - 0.6)]]
        style = str(rng.choice(FURNITURE))
        inner = (room.x0 + 1.2, room.x1 - 1.2)
        depths = (2.4, room.depth - 1.4)
        placed: list[tuple[float, float, float]] = []  # (x, y, radius)

        def free(x, y, r):
            return all(math.hypot(x - cx, y - cy) > r + cr for cx, cy, cr in keep_clear) and \
                all(math.hypot(x - px, y - py) > r + pr + 0.55 for px, py, pr in placed)

        def put(obstacle, x, y, r):
            if inner[0] <= x <= inner[1] and free(x, y, r):
                self.obstacles.append(obstacle)
                placed.append((x, y, r))

        if style == "rows":
            size = (float(rng.uniform(0.9, 1.4)), float(rng.uniform(0.45, 0.7)))
            for d in np.arange(depths[0], depths[1], float(rng.uniform(1.7, 2.2))):
                for x in np.arange(inner[0] + 0.3, inner[1], float(rng.uniform(2.0, 2.6))):
                    y = hall_y + s * float(d)
                    put(_box(x, y, *size, 0.75, "desk"), x, y, min(size) / 2)
        elif style == "clusters":
            for _ in range(int(rng.integers(2, 4))):
                x, d = float(rng.uniform(*inner)), float(rng.uniform(*depths))
                y = hall_y + s * d
                put(_box(x, y, 1.3, 1.3, 0.75, "desk", float(rng.uniform(0, 1.5))), x, y, 0.95)
        elif style == "columns":
            for _ in range(int(rng.integers(1, 4))):
                x, d = float(rng.uniform(*inner)), float(rng.uniform(*depths))
                y = hall_y + s * d
                put(_box(x, y, 0.5, 0.5, self.height, "pillar"), x, y, 0.36)
        if rng.uniform() < 0.7:  # a bin by the far wall
            x = float(rng.uniform(*inner))
            y = hall_y + s * (room.depth - 0.4)
            put(_cyl(x, y, 0.2, 0.6, "bin"), x, y, 0.2)

    def hallway_clutter(self, rooms: list[Room], openings: list[tuple[float, float]]) -> None:
        """Bins, cabinets, pillars along the walls and people, never in front of a door or a
        branch and never leaving less than 1.1 m to pass."""
        rng, W, L = self.rng, self.W, self.L
        doors = [(r.door[0] - 0.8, r.door[1] + 0.8) for r in rooms]
        doors += [(a - 0.8, b + 0.8) for a, b in openings]
        for x in np.arange(4.0, L - 3.0, float(rng.uniform(4.0, 9.0))):
            x = float(x + rng.uniform(-1.0, 1.0))
            if any(a <= x <= b for a, b in doors) or x < 3.0:
                continue
            kind = str(rng.choice(["bin", "cabinet", "pillar", "person", "none"]))
            side = float(rng.choice([-1.0, 1.0]))
            wall_y = 0.0 if side < 0 else W
            if kind == "bin":
                self.obstacles.append(_cyl(x, wall_y - side * 0.3, 0.2, 0.65, "bin"))
            elif kind == "cabinet" and W >= 2.4:
                self.obstacles.append(_box(x, wall_y - side * 0.27, 1.0, 0.45, 1.4, "cabinet"))
            elif kind == "pillar":
                self.obstacles.append(_box(x, wall_y - side * 0.2, 0.4, 0.4, self.height, "pillar"))
            elif kind == "person" and W >= 2.6:
                self.obstacles.append(_cyl(x, wall_y - side * 0.5, 0.22, 1.7, "person"))
        for x in np.arange(2.0, L - 2.0, float(rng.uniform(5.0, 10.0))):  # closed office doors
            x = float(x)
            if any(a - 1.0 <= x <= b for a, b in doors):
                continue
            y = 0.02 if rng.uniform() < 0.5 else W - 0.02
            near = [o for o in self.obstacles if abs(o["center"][1] - y) < 0.8]
            if not any(abs(x - o["center"][0]) < 1.2 for o in near):
                self.walls.append({"from": [r3(x), y], "to": [r3(x + 0.9), y], "material": "office_door"})


def check_floor(doc: dict, trials: int = 20, seed: int = 0) -> dict[str, float]:
    """The scripted expert's success rate per task on the floor: the lowest over the door
    rules (a collection may use any of them: `smil experiment table2 --doors`), each
    route driven once (`distinct_door_rules`)."""
    from sim.expert import distinct_door_rules
    from sim.trials import run_expert_trials, summarize
    from sim.world import World

    world = World(parse_map(doc, source=doc["name"]))
    rates = {}
    for task in TASKS:
        rules = distinct_door_rules(task)
        rates[task] = min(summarize(run_expert_trials(world, task, trials, seed=seed, doors=rule))
                          [task]["success_rate"] for rule in rules)
    return rates


class GenerationError(SmilError, ValueError):
    """No draw of a seed made a floor the expert drives well enough."""


def generate(seed: int, trials: int = 20, attempts: int = 20) -> tuple[dict, dict[str, float]]:
    """The floor for `seed` that the expert drives at MIN_SUCCESS or better on every task:
    draws (seed, 0), (seed, 1), ... and rejects the others. GenerationError if none passes."""
    best = None
    for attempt in range(attempts):
        doc = floor_for_seed(seed, attempt)
        rates = check_floor(doc, trials)
        if min(rates.values()) >= MIN_SUCCESS:
            return doc, rates
        best = rates
    raise GenerationError(f"no floor for seed {seed} passed the expert in {attempts} draws (last: {best})")


# -- obstacles ---------------------------------------------------------------------------------------
def _box(x, y, sx, sy, h, material, yaw=0.0):
    return {"shape": "box", "center": [r3(x), r3(y)], "size": [r3(sx), r3(sy)],
            "yaw": r3(yaw), "height": h, "material": material}


def _cyl(x, y, r, h, material):
    return {"shape": "cylinder", "center": [r3(x), r3(y)], "radius": r, "height": h,
            "material": material}
