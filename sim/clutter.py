"""Clutter randomization, per arrangement, for collection only: the same floor (walls,
rooms, doors, the classrooms' desks and chairs, the task starts) with its loose obstacles
put elsewhere in the region they stand in. Loose: every obstacle in a hallway (bins,
cabinets, people, blocks, pillars) and whatever stands against a classroom's wall (bins,
pillars, cabinets). Trained on one floor, a policy otherwise sees each obstacle in one
place and learns the places rather than the avoiding: on floor 1, traverse_hallway ended on
a bin and a person standing where floor 3 has none, and to_hallway on a pillar by a
classroom's wall, which floor 3's classrooms do not have.

Three more kinds change more (collection's `--clutter doors|full|pillars`; not the default
`random`, docs/results.md says how they drove): `doors` moves the closed doors too, `full`
the closed doors and the classrooms' furniture, `pillars` adds a pillar against a wall of
every classroom (floor 1 has one in each of its classrooms, floor 3 none: a policy trained
there drove into them on to_hallway). A classroom's free-standing furniture (desks, chairs)
moves as one, up to 0.6 m each way, each piece jittered by up to 0.1 m and 0.15 rad: floor
3's four classrooms are laid out alike, and the aisles a policy learns to drive there are
not where floor 1's are.

Closed doors (panels: a wall mounted flat on a hallway wall) move too, to either side of
the hallway: floor 3's six all hang on the right-hand wall and its classroom doors open on
the left, floor 1's hang on the left, and a policy trained on floor 3 turned into the first
of them in every to_classroom trial on floor 1 (docs/results.md).

Rules: an obstacle that stood against a wall goes against a wall of its region (as far from
it, turned with it), a free-standing one anywhere in its region; none within 1.4 m of a
door's middle or 1.5 m of a task start, at least 1.1 m left to pass beside it, and 1.2 m
from any other obstacle.
A panel goes on a hallway-facing stretch of a wall, at least 0.3 m from the stretch's ends
(a corner, a door's jamb), 1.4 m from any door's middle and 0.6 m from another panel.
An arrangement the scripted expert does not drive on every task (two starts each) is drawn
again; after ATTEMPTS draws the floor keeps its own clutter. Evaluation never rearranges.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sim.mapfile import Box, Cylinder, MapSpec, Obstacle, Wall
from sim.tasks import CLUTTER
from sim.world import World

ATTEMPTS = 8  # arrangements drawn before the floor keeps its own
AGAINST_WALL = 0.35  # m: an obstacle whose edge is this close to a wall stands against it
DOOR_CLEAR = 1.4  # m from a door's middle to an obstacle's edge
START_CLEAR = 1.5  # m from any task start to an obstacle's edge
PASSAGE = 1.1  # m left beside an obstacle, on one side at least
APART = 1.2  # m between two obstacles' edges
CHECK_TRIALS = 2  # expert runs per task on a drawn arrangement
PANEL_GAP = 0.05  # m: a wall this close to another along its whole length is mounted on it
PANEL_LONGEST = 2.0  # m: longer than this it is a wall, not a closed door
PANEL_END_CLEAR = 0.3  # m from either end of the wall stretch a panel hangs on
PANEL_APART = 0.6  # m between two panels' ends
HALLWAY_PROBE = 0.3  # m out from a wall, where a point tells which side faces a hallway
FURNITURE_SHIFT = 0.6  # m each way at most: a classroom's desks and chairs move together
FURNITURE_JITTER = 0.1  # m each way, and FURNITURE_TURN rad, each piece on its own
FURNITURE_TURN = 0.15
FURNITURE_WALL_GAP = 0.5  # m from a piece's edge to a wall (or as near as it stood, if nearer)
PILLAR_SIDE = 0.5  # m: the square pillar `pillars` adds to each classroom (floor 1's)
PILLAR_GAP = 0.02  # m between the added pillar and its wall
PILLAR_APART = 0.6  # m from an added pillar to another obstacle: it may stand beside a desk
# row, as floor 1's do (APART would keep it to the rooms' back walls, behind the desks)


@dataclasses.dataclass(frozen=True)
class Arrangement:
    """Which arrangement a run drives among: its seed, and what moves besides the loose
    obstacles: the closed doors (`doors`), the classrooms' furniture (`furniture`); and
    whether a pillar is added against a wall of every classroom (`pillars`)."""
    seed: int
    doors: bool = False
    furniture: bool = False
    pillars: bool = False

    @classmethod
    def of_kind(cls, seed: int, kind: str) -> Arrangement:
        """The arrangement of collection's `--clutter KIND` (sim/tasks.CLUTTER, not fixed)."""
        return cls(seed, **KINDS[kind])

    def apply(self, spec: MapSpec, check: bool = True) -> MapSpec:
        """The floor with its loose obstacles arranged anew from the seed (the same seed, the
        same arrangement), and what else this arrangement moves or adds: its obstacles are
        the furniture first, in the floor's order, then the loose ones, then the added
        pillars. The floor itself if no arrangement passes `check` (the expert drives every
        task) or it has nothing to move."""
        return _rearranged(spec, self, check)

    def metadata(self) -> dict[str, str]:
        """What an episode recorded among it says of it: `clutter` (the seed), and a key
        per change made besides the loose obstacles (`clutter_doors`, `clutter_full` where
        the classrooms' furniture moved, `clutter_pillars`)."""
        return {"clutter": str(self.seed),
                **{key: "true" for name, key in _METADATA_KEYS.items() if getattr(self, name)}}


_METADATA_KEYS = {"doors": "clutter_doors", "furniture": "clutter_full", "pillars": "clutter_pillars"}
assert set(_METADATA_KEYS) == {f.name for f in dataclasses.fields(Arrangement)} - {"seed"}


# what moves (or is added) besides the loose obstacles, for each of collection's `--clutter` kinds
KINDS = {"random": {}, "doors": {"doors": True}, "full": {"doors": True, "furniture": True},
         "pillars": {"pillars": True}}
assert set(KINDS) == set(CLUTTER) - {"fixed"}, "sim/tasks.Clutter and KINDS name the same kinds"


@dataclasses.dataclass(frozen=True)
class _Loose:
    """An obstacle to place in its region: against a wall, `hug` m from its centre to the
    wall (None: free-standing), turned as the wall it stood by (`along`) turns into the new,
    at least `apart` m from any other obstacle."""
    ob: Obstacle
    region: int
    hug: float | None
    along: np.ndarray
    apart: float = APART


def _rearranged(spec: MapSpec, arrangement: Arrangement, check: bool) -> MapSpec:
    doors, furniture, pillars = arrangement.doors, arrangement.furniture, arrangement.pillars
    walls = World(dataclasses.replace(spec, obstacles=()))
    panels = _panels(spec, walls) if doors else set()
    fixed_walls = tuple(w for i, w in enumerate(spec.walls) if i not in panels)
    region_of = [int(walls.region_index(np.array([o.center[0]]), np.array([o.center[1]]))[0])
                 for o in spec.obstacles]
    loose = [r >= 0 and (spec.regions[r].kind == "hallway" or _against_wall(walls, o))
             for o, r in zip(spec.obstacles, region_of)]
    movable = [_as_loose(walls, o, r) for o, r, m in zip(spec.obstacles, region_of, loose) if m]
    if pillars:
        movable += _added_pillars(spec)
    fixed = [(o, r) for o, r, m in zip(spec.obstacles, region_of, loose) if not m]
    if not (movable or panels or (furniture and any(r >= 0 for _, r in fixed))):
        return spec
    rng = np.random.default_rng([arrangement.seed, 0xC1077E4])
    for _ in range(ATTEMPTS):
        kept = _shift_furniture(spec, walls, fixed, rng) if furniture else tuple(o for o, _ in fixed)
        placed = _draw(spec, walls, movable, kept, rng)
        hung = _hang(spec, walls, fixed_walls, [spec.walls[i] for i in panels], rng) if doors else []
        if placed is None or hung is None:
            continue
        candidate = dataclasses.replace(spec, walls=fixed_walls + tuple(hung),
                                        obstacles=kept + tuple(placed))
        if not check or _expert_drives(candidate, int(rng.integers(1 << 30))):
            return candidate
    return spec


def _as_loose(walls: World, ob: Obstacle, region: int) -> _Loose:
    d_wall, _, along = _nearest_wall(walls.segments, *ob.center)
    return _Loose(ob, region, d_wall if _against_wall(walls, ob) else None, along)


def _added_pillars(spec: MapSpec) -> list[_Loose]:
    """One square pillar, the floor's own pillars' material, to stand against a wall of each
    classroom (where it stands is drawn with the loose obstacles)."""
    own = [o for o in spec.obstacles if isinstance(o, Box) and max(o.size) <= 0.6
           and o.height >= spec.wall_height - 0.05]
    material = own[0].material if own else spec.walls[0].material
    pillar = Box((0.0, 0.0), (PILLAR_SIDE, PILLAR_SIDE), 0.0, spec.wall_height, material)
    return [_Loose(pillar, i, PILLAR_SIDE / 2 + PILLAR_GAP, np.array([1.0, 0.0]), PILLAR_APART)
            for i, r in enumerate(spec.regions) if r.kind == "classroom"]


def _against_wall(walls: World, ob: Obstacle) -> bool:
    d, _, along = _nearest_wall(walls.segments, *ob.center)
    return d - _half_depth(ob, along) <= AGAINST_WALL


def extent(ob: Obstacle) -> float:
    """Radius of the disc an obstacle fits in."""
    return ob.radius if isinstance(ob, Cylinder) else math.hypot(*ob.size) / 2


def _draw(spec: MapSpec, walls: World, movable: list[_Loose], kept: tuple[Obstacle, ...],
          rng: np.random.Generator, tries: int = 200) -> list[Obstacle] | None:
    """Every movable obstacle at a new place in its own region obeying the rules, or None if
    one finds none."""
    doors, starts = _doors(spec), _starts(spec)
    placed: list[Obstacle] = []
    for item in movable:
        ob, region, d_wall, along = item.ob, item.region, item.hug, item.along
        hugs = d_wall is not None
        e = extent(ob)
        polygon = np.asarray(spec.regions[region].polygon)
        lo, hi = polygon.min(axis=0), polygon.max(axis=0)
        for _ in range(tries):
            x, y = rng.uniform(lo, hi)
            if int(walls.region_index(np.array([x]), np.array([y]))[0]) != region:
                continue
            d, foot, direction = _nearest_wall(walls.segments, x, y)
            normal = (np.array([x, y]) - foot) / max(d, 1e-9)
            if hugs:  # against the nearest wall, as far from it as it stood from its own
                x, y = foot + normal * d_wall
                if walls.clearance_at(x, y) < d_wall - 0.01:  # another wall is nearer: a corner
                    continue
            elif d < e + 0.05:
                continue
            near_gap = (d_wall if hugs else d) - e
            far_gap = _ray(walls.segments, (x, y), normal) - e
            if max(near_gap, far_gap) < PASSAGE:
                continue
            if any(math.dist((x, y), p) < e + DOOR_CLEAR for p in doors) or \
                    any(math.dist((x, y), p) < e + START_CLEAR for p in starts) or \
                    any(math.dist((x, y), o.center) < e + extent(o) + item.apart for o in (*placed, *kept)):
                continue
            placed.append(_moved(ob, (float(x), float(y)), along, direction))
            break
        else:
            return None
    return placed


def _shift_furniture(spec: MapSpec, walls: World, furniture: list[tuple[Obstacle, int]],
                     rng: np.random.Generator, tries: int = 50) -> tuple[Obstacle, ...]:
    """Each classroom's free-standing furniture moved by one offset, each piece jittered and
    turned a little: the rows stay rows, the aisles move. A room where no draw keeps every
    piece in it, off the walls, and clear of the doors and starts keeps its own."""
    doors, starts = _doors(spec), _starts(spec)
    out = [o for o, _ in furniture]
    for room in sorted({r for _, r in furniture if r >= 0}):
        pieces = [i for i, (_, r) in enumerate(furniture) if r == room]
        for _ in range(tries):
            shift = rng.uniform(-FURNITURE_SHIFT, FURNITURE_SHIFT, 2)
            moved = [_jittered(out[i], shift, rng) for i in pieces]
            if all(_fits(walls, room, out[i], new, doors, starts) for i, new in zip(pieces, moved)):
                for i, new in zip(pieces, moved):
                    out[i] = new
                break
    return tuple(out)


def _jittered(ob: Obstacle, shift: np.ndarray, rng: np.random.Generator) -> Obstacle:
    center = np.asarray(ob.center) + shift + rng.uniform(-FURNITURE_JITTER, FURNITURE_JITTER, 2)
    return _placed(ob, center, float(rng.uniform(-FURNITURE_TURN, FURNITURE_TURN)))


def _fits(walls: World, room: int, old: Obstacle, new: Obstacle, doors, starts) -> bool:
    """The moved piece is in its room and no nearer a wall, door or start than the rules
    allow (or than it stood, where it stood nearer)."""
    if int(walls.region_index(np.array([new.center[0]]), np.array([new.center[1]]))[0]) != room:
        return False
    e = extent(new)

    def no_nearer(points, rule):
        before = min((math.dist(old.center, p) for p in points), default=math.inf) - e
        after = min((math.dist(new.center, p) for p in points), default=math.inf) - e
        return after >= min(before, rule) - 1e-6

    wall_before = walls.clearance_at(*old.center) - e
    wall_after = walls.clearance_at(*new.center) - e
    return wall_after >= min(wall_before, FURNITURE_WALL_GAP) - 1e-6 and \
        no_nearer(doors, DOOR_CLEAR) and no_nearer(starts, START_CLEAR)


def _panels(spec: MapSpec, walls: World) -> set[int]:
    """Indices of the walls mounted flat on another wall, facing a hallway (closed doors)."""
    segs = np.array([(*w.start, *w.end) for w in spec.walls], dtype=np.float64).reshape(-1, 4)
    out = set()
    for i, w in enumerate(spec.walls):
        if math.dist(w.start, w.end) > PANEL_LONGEST:
            continue
        others = np.delete(segs, i, axis=0)
        feet = [_nearest_wall(others, *end) for end in (w.start, w.end)]
        if not all(d <= PANEL_GAP for d, _, _ in feet):
            continue
        mid = (np.add(w.start, w.end) / 2)
        out_dir = mid - (feet[0][1] + feet[1][1]) / 2
        probe = mid + out_dir / max(np.linalg.norm(out_dir), 1e-9) * HALLWAY_PROBE
        if walls.environment_at(*probe) == "hallway":
            out.add(i)
    return out


def _hang(spec: MapSpec, walls: World, fixed: tuple[Wall, ...], panels: list[Wall],
          rng: np.random.Generator, tries: int = 200) -> list[Wall] | None:
    """Each panel on a hallway-facing stretch of a fixed wall, either side of the hallway,
    as far off it as it hung before; None if one finds no place."""
    doors = _doors(spec)
    hosts = [w for w in fixed if math.dist(w.start, w.end) > 2 * PANEL_END_CLEAR]
    length = np.array([math.dist(w.start, w.end) for w in hosts])
    fixed_segs = np.array([(*w.start, *w.end) for w in fixed])
    hung: list[tuple[np.ndarray, float, Wall]] = []  # (middle, half length, panel)
    for panel in panels:
        half = math.dist(panel.start, panel.end) / 2
        gap, _, _ = _nearest_wall(fixed_segs, *panel.start)
        for _ in range(tries):
            host = hosts[int(rng.choice(len(hosts), p=length / length.sum()))]
            a, b = np.asarray(host.start, dtype=float), np.asarray(host.end, dtype=float)
            span = float(np.linalg.norm(b - a))
            if span < 2 * (half + PANEL_END_CLEAR):
                continue
            u = (b - a) / span
            side = np.array([-u[1], u[0]]) * (1 if rng.random() < 0.5 else -1)
            mid = a + u * rng.uniform(half + PANEL_END_CLEAR, span - half - PANEL_END_CLEAR)
            ends = (mid - u * half + side * gap, mid + u * half + side * gap)
            if not all(walls.environment_at(*(e + side * HALLWAY_PROBE)) == "hallway" for e in ends) or \
                    any(math.dist(mid, d) < half + DOOR_CLEAR for d in doors) or \
                    any(math.dist(mid, m) < half + h + PANEL_APART for m, h, _ in hung):
                continue
            hung.append((mid, half, dataclasses.replace(
                panel, start=tuple(round(float(v), 3) for v in ends[0]),
                end=tuple(round(float(v), 3) for v in ends[1]))))
            break
        else:
            return None
    return [w for _, _, w in hung]


def _moved(ob: Obstacle, center: tuple[float, float], old_wall: np.ndarray,
           new_wall: np.ndarray) -> Obstacle:
    turn = math.atan2(new_wall[1], new_wall[0]) - math.atan2(old_wall[1], old_wall[0])
    return _placed(ob, center, turn)


def _placed(ob: Obstacle, center, turn: float) -> Obstacle:
    """The obstacle at `center` (to the millimetre), turned by `turn` (a cylinder has no
    turn to take)."""
    c = (round(float(center[0]), 3), round(float(center[1]), 3))
    if isinstance(ob, Cylinder):
        return dataclasses.replace(ob, center=c)
    return dataclasses.replace(ob, center=c, yaw=round(ob.yaw + turn, 3))


def _doors(spec: MapSpec) -> list[tuple[float, float]]:
    return [r.door.center for r in spec.regions if r.door is not None]


def _starts(spec: MapSpec) -> list[tuple[float, float]]:
    return [p[:2] for poses in spec.starts.values() for p in poses]


def _half_depth(ob: Obstacle, wall: np.ndarray) -> float:
    """How far the obstacle reaches from its centre towards a wall running along `wall`."""
    if isinstance(ob, Cylinder):
        return ob.radius
    rel = ob.yaw - math.atan2(wall[1], wall[0])
    return abs(math.sin(rel)) * ob.size[0] / 2 + abs(math.cos(rel)) * ob.size[1] / 2


def _nearest_wall(segments: np.ndarray, x: float, y: float):
    """(distance, foot point, unit direction) of the wall segment nearest the point."""
    a, b = segments[:, :2], segments[:, 2:]
    ab = b - a
    t = np.clip(((np.array([x, y]) - a) * ab).sum(1) / (ab * ab).sum(1), 0, 1)
    feet = a + t[:, None] * ab
    dist = np.hypot(feet[:, 0] - x, feet[:, 1] - y)
    k = int(np.argmin(dist))
    return float(dist[k]), feet[k], ab[k] / np.linalg.norm(ab[k])


def _ray(segments: np.ndarray, origin, direction: np.ndarray) -> float:
    """Distance along the ray to the first wall it meets (inf if none)."""
    o, d = np.asarray(origin, dtype=float), np.asarray(direction, dtype=float)
    a, ab = segments[:, :2], segments[:, 2:] - segments[:, :2]
    denom = d[0] * ab[:, 1] - d[1] * ab[:, 0]
    ok = np.abs(denom) > 1e-12
    ao = a - o
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ao[:, 0] * ab[:, 1] - ao[:, 1] * ab[:, 0]) / denom  # along the ray
        s = (ao[:, 0] * d[1] - ao[:, 1] * d[0]) / denom  # along the segment
    hit = ok & (t > 1e-6) & (s >= 0) & (s <= 1)
    return float(t[hit].min()) if hit.any() else math.inf


def _expert_drives(spec: MapSpec, seed: int) -> bool:
    from sim.tasks import TASKS
    from sim.trials import run_expert_trials

    world = World(spec)
    return all(r.success for task in TASKS
               for r in run_expert_trials(world, task, CHECK_TRIALS, seed=seed))

