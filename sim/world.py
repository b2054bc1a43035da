"""A map compiled into arrays: collision segments and circles, region tests, clearance."""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable
from typing import TypeVar

import numba
import numpy as np

from sim.mapfile import Box, Cylinder, MapSpec, Region

ROBOT_RADIUS = 0.17  # m, iRobot Create 2 footprint as a disk


class World:
    """Static geometry of one map, in arrays the dynamics, renderer and planner share."""

    robot_radius = ROBOT_RADIUS

    def __init__(self, spec: MapSpec):
        self.spec = spec
        segs, circles, boxes = [], [], []
        for w in spec.walls:
            segs.append((*w.start, *w.end))
        for ob in spec.obstacles:
            if isinstance(ob, Box):
                corners = ob.corners()
                boxes.append(corners)
                for a, b in zip(corners, corners[1:] + corners[:1]):
                    segs.append((*a, *b))
            elif isinstance(ob, Cylinder):
                circles.append((*ob.center, ob.radius))
        self.segments = np.asarray(segs, dtype=np.float64).reshape(-1, 4)
        self.circles = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
        self.box_corners = np.asarray(boxes, dtype=np.float64).reshape(-1, 4, 2)
        self.regions: tuple[Region, ...] = spec.regions
        # all region polygons in one array, with offsets, for the compiled point test
        polys = [np.asarray(r.polygon, dtype=np.float64) for r in spec.regions]
        self._poly_points = np.concatenate(polys)
        self._poly_offsets = np.cumsum([0] + [len(p) for p in polys]).astype(np.int64)

    # -- regions -----------------------------------------------------------------------
    def region_index(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Index into `regions` of the region holding each point, -1 where none does."""
        xs, ys = np.broadcast_arrays(np.asarray(xs, dtype=np.float64),
                                     np.asarray(ys, dtype=np.float64))
        out = _region_index(xs.ravel(), ys.ravel(), self._poly_points, self._poly_offsets)
        return out.reshape(xs.shape)

    def region_at(self, x: float, y: float) -> Region | None:
        i = int(self.region_index(np.array([x]), np.array([y]))[0])
        return self.regions[i] if i >= 0 else None

    def environment_at(self, x: float, y: float) -> str | None:
        r = self.region_at(x, y)
        return r.kind if r else None

    # -- clearance ---------------------------------------------------------------------
    def clearance(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Distance from each point to the nearest wall or obstacle; 0 inside an obstacle."""
        xs, ys = np.broadcast_arrays(np.asarray(xs, dtype=np.float64),
                                     np.asarray(ys, dtype=np.float64))
        d = _clearance(xs.ravel(), ys.ravel(), self.segments, self.circles, self.box_corners)
        return d.reshape(xs.shape)

    def clearance_at(self, x: float, y: float) -> float:
        return float(self.clearance(np.array([x]), np.array([y]))[0])

    def collides(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """True where a robot disk centred at the point touches a wall or obstacle."""
        return self.clearance(xs, ys) < self.robot_radius


@numba.njit(cache=True)
def _region_index(xs, ys, points, offsets):
    """First polygon holding each point (even-odd rule), -1 for none."""
    out = np.full(xs.shape[0], -1, dtype=np.int64)
    for i in range(xs.shape[0]):
        x, y = xs[i], ys[i]
        for k in range(offsets.shape[0] - 1):
            lo, hi = offsets[k], offsets[k + 1]
            inside = False
            for j in range(lo, hi):
                x0, y0 = points[j, 0], points[j, 1]
                nxt = j + 1 if j + 1 < hi else lo
                x1, y1 = points[nxt, 0], points[nxt, 1]
                if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
                    inside = not inside
            if inside:
                out[i] = k
                break
    return out


@numba.njit(cache=True)
def _clearance(xs, ys, segs, circles, boxes):
    out = np.empty(xs.shape[0])
    for i in range(xs.shape[0]):
        x, y = xs[i], ys[i]
        best = np.inf
        for k in range(segs.shape[0]):
            ax, ay = segs[k, 0], segs[k, 1]
            ex, ey = segs[k, 2] - ax, segs[k, 3] - ay
            t = ((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey)
            t = min(1.0, max(0.0, t))
            dx, dy = x - ax - t * ex, y - ay - t * ey
            best = min(best, dx * dx + dy * dy)
        best = np.sqrt(best)
        for k in range(circles.shape[0]):
            d = np.sqrt((x - circles[k, 0]) ** 2 + (y - circles[k, 1]) ** 2) - circles[k, 2]
            best = min(best, max(d, 0.0))
        for k in range(boxes.shape[0]):  # inside a (convex, counter-clockwise) box
            inside = True
            for j in range(4):
                ax, ay = boxes[k, j, 0], boxes[k, j, 1]
                bx, by = boxes[k, (j + 1) % 4, 0], boxes[k, (j + 1) % 4, 1]
                if (bx - ax) * (y - ay) - (by - ay) * (x - ax) < 0.0:
                    inside = False
                    break
            if inside:
                best = 0.0
        out[i] = best
    return out


T = TypeVar("T")


def per_world(build: Callable[[World], T]) -> Callable[[World], T]:
    """`build(world)` once a world, kept while the world lives (a world's map does not
    change: clutter and appearance make new worlds)."""
    built: weakref.WeakKeyDictionary[World, T] = weakref.WeakKeyDictionary()

    @functools.wraps(build)
    def get(world: World) -> T:
        if world not in built:
            built[world] = build(world)
        return built[world]
    return get
