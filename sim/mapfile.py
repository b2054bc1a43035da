"""Map files in the `smil-map/1` format (docs/maps.md): dataclasses and a validating loader.

Every mistake is a `MapError` naming the file, the JSON path (`$.obstacles[3].size`) and
what is wrong. Unknown keys are errors, never silently ignored.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from errors import SmilError
from sim.tasks import START_KIND, TASKS

FORMAT = "smil-map/1"
PATTERNS = ("plain", "stripes", "bricks", "checker", "noise")
REGION_KINDS = ("hallway", "classroom")
MAPS_DIR = Path(__file__).parent / "maps"
MIN_OBSTACLE_HEIGHT = 0.4  # lower than the camera (0.35 m) would show a top face we do not draw


class MapError(SmilError, ValueError):
    """A map file that cannot be used, with where and why."""

    def __init__(self, source: str, path: str, message: str):
        self.source, self.path, self.message = source, path, message
        super().__init__(f"{source}: {path}: {message}")

    def __reduce__(self):  # raised in a worker process, it must cross back whole
        return MapError, (self.source, self.path, self.message)


@dataclass(frozen=True)
class Material:
    color: tuple[int, int, int]
    pattern: str = "plain"


@dataclass(frozen=True)
class Wall:
    start: tuple[float, float]
    end: tuple[float, float]
    material: str


@dataclass(frozen=True)
class Door:
    start: tuple[float, float]
    end: tuple[float, float]

    @property
    def center(self) -> tuple[float, float]:
        return ((self.start[0] + self.end[0]) / 2, (self.start[1] + self.end[1]) / 2)

    @property
    def width(self) -> float:
        return math.dist(self.start, self.end)

    def off_axis(self, x, y):
        """Distance of the point(s) from the door's axis, the line across the opening
        through its centre (scalars or arrays)."""
        (ax, ay), (bx, by), (cx, cy) = self.start, self.end, self.center
        return abs((x - cx) * (bx - ax) + (y - cy) * (by - ay)) / self.width


@dataclass(frozen=True)
class Region:
    id: str
    kind: str
    polygon: tuple[tuple[float, float], ...]
    floor: str
    door: Door | None = None

    def door_inward(self) -> tuple[float, float]:
        """Unit normal of the door's line that points into the region (towards the mean of
        its vertices). Only for a region with a door (a classroom)."""
        if self.door is None:
            raise ValueError(f"region {self.id!r} has no door")
        (ax, ay), (bx, by) = self.door.start, self.door.end
        w = self.door.width
        nx, ny = -(by - ay) / w, (bx - ax) / w
        cx, cy = self.door.center
        px = sum(p[0] for p in self.polygon) / len(self.polygon)
        py = sum(p[1] for p in self.polygon) / len(self.polygon)
        return (nx, ny) if (px - cx) * nx + (py - cy) * ny > 0 else (-nx, -ny)


@dataclass(frozen=True)
class Box:
    center: tuple[float, float]
    size: tuple[float, float]
    yaw: float
    height: float
    material: str

    def corners(self) -> list[tuple[float, float]]:
        """Counter-clockwise corners in the map frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = self.size[0] / 2, self.size[1] / 2
        local = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
        return [(self.center[0] + c * x - s * y, self.center[1] + s * x + c * y) for x, y in local]


@dataclass(frozen=True)
class Cylinder:
    center: tuple[float, float]
    radius: float
    height: float
    material: str


Obstacle = Box | Cylinder
Pose = tuple[float, float, float]


@dataclass(frozen=True)
class MapSpec:
    name: str
    wall_height: float
    materials: dict[str, Material]
    walls: tuple[Wall, ...]
    regions: tuple[Region, ...]
    obstacles: tuple[Obstacle, ...]
    starts: dict[str, tuple[Pose, ...]]
    ceiling: str | None = None
    source: str = field(default="<memory>", compare=False)

    def region(self, region_id: str) -> Region:
        return next(r for r in self.regions if r.id == region_id)

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) over walls and regions."""
        pts = [p for w in self.walls for p in (w.start, w.end)]
        pts += [p for r in self.regions for p in r.polygon]
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        return min(xs), min(ys), max(xs), max(ys)


def builtin_maps() -> list[str]:
    """The names of the maps that ship in `sim/maps/`."""
    return sorted(p.stem for p in MAPS_DIR.glob("*.json"))


def resolve_map_path(name_or_path: str) -> Path:
    """A NAME is looked up in `sim/maps/`; anything with a suffix or a slash is a path."""
    p = Path(name_or_path)
    if p.suffix or "/" in name_or_path or p.exists():
        return p
    return MAPS_DIR / f"{name_or_path}.json"


def load_map(name_or_path: str | Path) -> MapSpec:
    path = resolve_map_path(str(name_or_path))
    source = str(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        available = ", ".join(builtin_maps())
        raise MapError(source, "$", f"no such map file (built-in maps: {available})") from None
    except OSError as e:
        raise MapError(source, "$", f"cannot read: {e.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise MapError(source, "$", f"invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    return parse_map(data, source)


def parse_map(data: Any, source: str = "<memory>") -> MapSpec:
    spec = _Parser(source).map(data)
    _check_semantics(spec)
    return spec


class _Parser:
    """Reads the JSON tree with the current path, so errors can say where they are."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, message: str) -> MapError:
        return MapError(self.source, path, message)

    def obj(self, v: Any, path: str, required: set[str], optional: set[str] = frozenset()) -> dict:
        if not isinstance(v, dict):
            raise self.fail(path, f"expected an object, got {_kind(v)}")
        for key in v:
            if key not in required and key not in optional:
                allowed = ", ".join(sorted(required | set(optional)))
                raise self.fail(f"{path}.{key}", f"unknown key (allowed: {allowed})")
        for key in sorted(required):
            if key not in v:
                raise self.fail(f"{path}.{key}", "missing required key")
        return v

    def num(self, v: Any, path: str, positive: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(path, f"expected a number, got {_kind(v)}")
        if positive and v <= 0:
            raise self.fail(path, f"must be positive, got {v}")
        return float(v)

    def string(self, v: Any, path: str) -> str:
        if not isinstance(v, str) or not v:
            raise self.fail(path, f"expected a non-empty string, got {_kind(v)}")
        return v

    def array(self, v: Any, path: str, length: int | None = None, min_length: int = 0) -> list:
        if not isinstance(v, list):
            raise self.fail(path, f"expected an array, got {_kind(v)}")
        if length is not None and len(v) != length:
            raise self.fail(path, f"expected {length} items, got {len(v)}")
        if len(v) < min_length:
            raise self.fail(path, f"expected at least {min_length} items, got {len(v)}")
        return v

    def point(self, v: Any, path: str) -> tuple[float, float]:
        a = self.array(v, path, 2)
        return (self.num(a[0], f"{path}[0]"), self.num(a[1], f"{path}[1]"))

    def material_ref(self, v: Any, path: str, materials: dict[str, Material]) -> str:
        name = self.string(v, path)
        if name not in materials:
            raise self.fail(path, f"unknown material {name!r} (defined: {', '.join(materials)})")
        return name

    def map(self, d: Any) -> MapSpec:
        self.obj(d, "$", {"format", "name", "wall_height", "materials", "walls", "regions",
                          "obstacles", "starts"}, {"ceiling", "description"})
        if d["format"] != FORMAT:
            raise self.fail("$.format", f"expected {FORMAT!r}, got {d['format']!r}")
        name = self.string(d["name"], "$.name")
        wall_height = self.num(d["wall_height"], "$.wall_height", positive=True)
        materials = self.materials(d["materials"])
        ceiling = None
        if "ceiling" in d:
            ceiling = self.material_ref(d["ceiling"], "$.ceiling", materials)
        walls = tuple(self.wall(w, f"$.walls[{i}]", materials)
                      for i, w in enumerate(self.array(d["walls"], "$.walls", min_length=1)))
        regions = tuple(self.region(r, f"$.regions[{i}]", materials)
                        for i, r in enumerate(self.array(d["regions"], "$.regions", min_length=1)))
        obstacles = tuple(self.obstacle(o, f"$.obstacles[{i}]", materials, wall_height)
                          for i, o in enumerate(self.array(d["obstacles"], "$.obstacles")))
        starts = self.starts(d["starts"])
        return MapSpec(name, wall_height, materials, walls, regions, obstacles, starts,
                       ceiling, self.source)

    def materials(self, d: Any) -> dict[str, Material]:
        if not isinstance(d, dict) or not d:
            raise self.fail("$.materials", f"expected a non-empty object, got {_kind(d)}")
        out = {}
        for key, m in d.items():
            path = f"$.materials.{key}"
            self.obj(m, path, {"color"}, {"pattern"})
            rgb = self.array(m["color"], f"{path}.color", 3)
            color = []
            for i, c in enumerate(rgb):
                if isinstance(c, bool) or not isinstance(c, int) or not 0 <= c <= 255:
                    raise self.fail(f"{path}.color[{i}]", f"expected an integer 0-255, got {c!r}")
                color.append(c)
            pattern = m.get("pattern", "plain")
            if pattern not in PATTERNS:
                raise self.fail(f"{path}.pattern",
                                f"unknown pattern {pattern!r} (one of {', '.join(PATTERNS)})")
            out[key] = Material(tuple(color), pattern)
        return out

    def wall(self, w: Any, path: str, materials) -> Wall:
        self.obj(w, path, {"from", "to", "material"})
        a, b = self.point(w["from"], f"{path}.from"), self.point(w["to"], f"{path}.to")
        if math.dist(a, b) < 1e-6:
            raise self.fail(path, "wall has zero length")
        return Wall(a, b, self.material_ref(w["material"], f"{path}.material", materials))

    def region(self, r: Any, path: str, materials) -> Region:
        self.obj(r, path, {"id", "kind", "polygon", "floor"}, {"door"})
        kind = self.string(r["kind"], f"{path}.kind")
        if kind not in REGION_KINDS:
            raise self.fail(f"{path}.kind", f"unknown kind {kind!r} (one of {', '.join(REGION_KINDS)})")
        poly = tuple(self.point(p, f"{path}.polygon[{i}]")
                     for i, p in enumerate(self.array(r["polygon"], f"{path}.polygon", min_length=3)))
        if abs(_polygon_area(poly)) < 1e-6:
            raise self.fail(f"{path}.polygon", "polygon has zero area")
        door = None
        if "door" in r:
            self.obj(r["door"], f"{path}.door", {"from", "to"})
            door = Door(self.point(r["door"]["from"], f"{path}.door.from"),
                        self.point(r["door"]["to"], f"{path}.door.to"))
        elif kind == "classroom":
            raise self.fail(f"{path}.door", "a classroom needs a door")
        floor = self.material_ref(r["floor"], f"{path}.floor", materials)
        return Region(self.string(r["id"], f"{path}.id"), kind, poly, floor, door)

    def obstacle(self, o: Any, path: str, materials, wall_height: float) -> Obstacle:
        if not isinstance(o, dict):
            raise self.fail(path, f"expected an object, got {_kind(o)}")
        shape = o.get("shape")
        if shape == "box":
            self.obj(o, path, {"shape", "center", "size", "height", "material"}, {"yaw", "kind"})
            size = self.point(o["size"], f"{path}.size")
            if min(size) <= 0:
                raise self.fail(f"{path}.size", f"sizes must be positive, got {list(size)}")
            ob = Box(self.point(o["center"], f"{path}.center"), size,
                     self.num(o.get("yaw", 0.0), f"{path}.yaw"),
                     self.num(o["height"], f"{path}.height", positive=True),
                     self.material_ref(o["material"], f"{path}.material", materials))
        elif shape == "cylinder":
            self.obj(o, path, {"shape", "center", "radius", "height", "material"}, {"kind"})
            ob = Cylinder(self.point(o["center"], f"{path}.center"),
                          self.num(o["radius"], f"{path}.radius", positive=True),
                          self.num(o["height"], f"{path}.height", positive=True),
                          self.material_ref(o["material"], f"{path}.material", materials))
        else:
            raise self.fail(f"{path}.shape", f"expected 'box' or 'cylinder', got {shape!r}")
        if not MIN_OBSTACLE_HEIGHT <= ob.height <= wall_height:
            raise self.fail(f"{path}.height", f"must be between {MIN_OBSTACLE_HEIGHT} and the "
                            f"wall height {wall_height}, got {ob.height}")
        if "kind" in o:
            self.string(o["kind"], f"{path}.kind")
        return ob

    def starts(self, d: Any) -> dict[str, tuple[Pose, ...]]:
        self.obj(d, "$.starts", set(TASKS))
        out = {}
        for task in TASKS:
            path = f"$.starts.{task}"
            poses = []
            for i, p in enumerate(self.array(d[task], path, min_length=1)):
                a = self.array(p, f"{path}[{i}]", 3)
                poses.append(tuple(self.num(v, f"{path}[{i}][{j}]") for j, v in enumerate(a)))
            out[task] = tuple(poses)
        return out


def _check_semantics(spec: MapSpec) -> None:
    """Cross-checks that need the whole map: doors, starts in free space of the right kind."""
    from sim.world import World  # the compiled geometry answers "where is free space"

    fail = lambda path, msg: MapError(spec.source, path, msg)  # noqa: E731
    ids = [r.id for r in spec.regions]
    for i, rid in enumerate(ids):
        if ids.index(rid) != i:
            raise fail(f"$.regions[{i}].id", f"duplicate region id {rid!r}")
    for i, r in enumerate(spec.regions):
        if r.door is None:
            continue
        path = f"$.regions[{i}].door"
        if not _segment_on_polygon(r.door, r.polygon):
            raise fail(path, f"door of {r.id} does not lie on its polygon's boundary")
        for j, w in enumerate(spec.walls):
            if _blocks_door(w, r.door):
                raise fail(path, f"door of {r.id} is blocked by $.walls[{j}]")
    if not any(r.kind == "hallway" for r in spec.regions):
        raise fail("$.regions", "the map needs at least one hallway region")
    if not any(r.kind == "classroom" for r in spec.regions):
        raise fail("$.regions", "the map needs at least one classroom region")
    world = World(spec)
    for task, poses in spec.starts.items():
        for i, (x, y, _) in enumerate(poses):
            path = f"$.starts.{task}[{i}]"
            kind = world.environment_at(x, y)
            if kind != START_KIND[task]:
                raise fail(path, f"start of {task} must be in a {START_KIND[task]}, "
                                 f"({x}, {y}) is in {kind or 'no region'}")
            if world.clearance_at(x, y) < world.robot_radius:
                raise fail(path, f"start ({x}, {y}) collides with a wall or obstacle")


def _polygon_area(poly) -> float:
    return 0.5 * sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(poly, poly[1:] + poly[:1]))


def _point_segment_distance(p, a, b) -> float:
    ax, ay = b[0] - a[0], b[1] - a[1]
    t = max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / (ax * ax + ay * ay)))
    return math.dist(p, (a[0] + t * ax, a[1] + t * ay))


def _segment_on_polygon(door: Door, poly) -> bool:
    edges = list(zip(poly, poly[1:] + poly[:1]))
    return any(_point_segment_distance(door.start, a, b) < 1e-3
               and _point_segment_distance(door.end, a, b) < 1e-3 for a, b in edges)


def _blocks_door(w: Wall, door: Door) -> bool:
    """A wall lying along the door opening or crossing it blocks the door."""
    (ax, ay), (bx, by) = door.start, door.end
    n = math.hypot(bx - ax, by - ay)
    ux, uy = (bx - ax) / n, (by - ay) / n

    def along(p):  # coordinate along the door line
        return (p[0] - ax) * ux + (p[1] - ay) * uy

    def across(p):  # signed distance from the door line
        return (p[0] - ax) * uy - (p[1] - ay) * ux

    s, e = across(w.start), across(w.end)
    if abs(s) < 1e-3 and abs(e) < 1e-3:  # collinear: blocked if it covers part of the gap
        lo, hi = sorted((along(w.start), along(w.end)))
        return min(hi, n) - max(lo, 0.0) > 0.05
    if s * e >= 0:  # both ends on one side (or touching the line): cannot cross
        return False
    t = s / (s - e)  # where the wall meets the door line
    hit = along((w.start[0] + t * (w.end[0] - w.start[0]), w.start[1] + t * (w.end[1] - w.start[1])))
    return 0.05 < hit < n - 0.05


def _kind(v: Any) -> str:
    return {dict: "an object", list: "an array", str: "a string", bool: "a boolean",
            type(None): "null"}.get(type(v), type(v).__name__)
