"""Grid planning for the scripted expert: clearance grid and cost-to-go fields.

A cost-to-go field (Dijkstra from the goal over an 8-connected grid, with a penalty near
obstacles) gives the way to the goal from every free cell, so the expert recovers from
wherever DART noise or a human pushed the robot, without replanning.
"""

from __future__ import annotations

import functools
import heapq
import math

import numba
import numpy as np

from sim.world import World, per_world

RESOLUTION = 0.1  # m per cell
MIN_CLEARANCE_MARGIN = 0.06  # m beyond the robot radius for a cell to be passable
PREFERRED_CLEARANCE = 0.6  # m: closer than this costs extra, so paths keep to the middle
CLEARANCE_PENALTY = 4.0
CENTRE_REACH = 2.0  # m: a little more than the widest hallway's half width (3.5 m / 2)


class Grid:
    """Clearance and region of every cell centre of the map's bounding box."""

    def __init__(self, world: World, resolution: float = RESOLUTION):
        self.world, self.res = world, resolution
        xmin, ymin, xmax, ymax = world.spec.bounds()
        self.x0, self.y0 = xmin - resolution, ymin - resolution
        self.nx = int(math.ceil((xmax - self.x0) / resolution)) + 2
        self.ny = int(math.ceil((ymax - self.y0) / resolution)) + 2
        xs, ys = self.centres()
        self.clearance = world.clearance(xs, ys)
        self.region = world.region_index(xs, ys)
        self.passable = self.clearance >= world.robot_radius + MIN_CLEARANCE_MARGIN
        excess = np.clip((PREFERRED_CLEARANCE - self.clearance) / PREFERRED_CLEARANCE, 0, 1)
        self.cost = 1.0 + CLEARANCE_PENALTY * excess  # per metre travelled through the cell

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        gx = self.x0 + (np.arange(self.nx) + 0.5) * self.res
        gy = self.y0 + (np.arange(self.ny) + 0.5) * self.res
        return np.meshgrid(gx, gy)  # (ny, nx)

    def cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding the point, clamped to the grid."""
        c = min(max(int((x - self.x0) / self.res), 0), self.nx - 1)
        r = min(max(int((y - self.y0) / self.res), 0), self.ny - 1)
        return r, c

    def centre(self, r: int, c: int) -> tuple[float, float]:
        return self.x0 + (c + 0.5) * self.res, self.y0 + (r + 0.5) * self.res

    def region_mask(self, region_ids) -> np.ndarray:
        return np.isin(self.region, list(region_ids))

    def field(self, goal: np.ndarray, allowed: np.ndarray, cost: np.ndarray | None = None) -> np.ndarray:
        """Cost to go (metres, clearance-weighted, or weighted by `cost` per metre) from each
        cell to the nearest goal cell; inf where the goal cannot be reached through allowed,
        passable cells."""
        free = allowed & self.passable
        return _dijkstra(goal & free, free, self.cost if cost is None else cost, self.res)

    @functools.cached_property
    def hallway_offset(self) -> np.ndarray:
        """How far each hallway cell is from the hallway's middle line: the largest
        clearance within CENTRE_REACH of it (in the hallway), less its own; 0 elsewhere."""
        halls = self.region_mask([i for i, r in enumerate(self.world.regions) if r.kind == "hallway"])
        inside = np.where(halls, self.clearance, 0.0)
        k = int(round(CENTRE_REACH / self.res))
        widest = _window_max(_window_max(inside, k, axis=0), k, axis=1)
        return np.where(halls, np.maximum(widest - self.clearance, 0.0), 0.0)


@per_world
def grid_for(world: World) -> Grid:
    """One grid per world, built on first use (a fraction of a second for a floor)."""
    return Grid(world)


def _window_max(a: np.ndarray, k: int, axis: int) -> np.ndarray:
    """The largest value within k cells either side along one axis (edges padded)."""
    pad = [(0, 0), (0, 0)]
    pad[axis] = (k, k)
    windows = np.lib.stride_tricks.sliding_window_view(np.pad(a, pad, constant_values=-np.inf),
                                                       2 * k + 1, axis=axis)
    return windows.max(axis=-1)


@numba.njit(cache=True)
def _dijkstra(goal, free, cost, res):
    ny, nx = free.shape
    dist = np.full((ny, nx), np.inf)
    heap = [(0.0, 0, 0)]
    heap.pop()
    for r in range(ny):
        for c in range(nx):
            if goal[r, c]:
                dist[r, c] = 0.0
                heap.append((0.0, r, c))
    heapq.heapify(heap)
    dr = (-1, -1, -1, 0, 0, 1, 1, 1)
    dc = (-1, 0, 1, -1, 1, -1, 0, 1)
    while heap:
        d, r, c = heapq.heappop(heap)
        if d > dist[r, c]:
            continue
        for k in range(8):
            rr, cc = r + dr[k], c + dc[k]
            if rr < 0 or rr >= ny or cc < 0 or cc >= nx or not free[rr, cc]:
                continue
            if dr[k] != 0 and dc[k] != 0 and not (free[r, cc] and free[rr, c]):
                continue  # no cutting corners diagonally past an obstacle
            step = res * (1.4142135623730951 if dr[k] != 0 and dc[k] != 0 else 1.0)
            nd = d + step * 0.5 * (cost[r, c] + cost[rr, cc])
            if nd < dist[rr, cc]:
                dist[rr, cc] = nd
                heapq.heappush(heap, (nd, rr, cc))
    return dist


@numba.njit(cache=True)
def descend(field, r, c, max_steps):
    """Cells visited by steepest descent of the field from (r, c), at most max_steps."""
    ny, nx = field.shape
    out = np.empty((max_steps, 2), dtype=np.int64)
    n = 0
    for _ in range(max_steps):
        best, br, bc = field[r, c], -1, -1
        for drr in (-1, 0, 1):
            for dcc in (-1, 0, 1):
                rr, cc = r + drr, c + dcc
                if 0 <= rr < ny and 0 <= cc < nx and field[rr, cc] < best:
                    best, br, bc = field[rr, cc], rr, cc
        if br < 0:
            break
        r, c = br, bc
        out[n, 0], out[n, 1] = r, c
        n += 1
    return out[:n]
