"""The simulated robot as an environment: `reset(task, seed)` and `step(action)`.

`VecEnv` steps N robots on one map together (batched dynamics, region tests and
rendering); `SimEnv` is the same machinery with N = 1, so both give the same results.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numba
import numpy as np

from sim.actions import Action
from sim.dynamics import step_poses, wrap_angle
from sim.mapfile import MapSpec, Region, load_map
from sim.render import DEFAULT_LOOK, Look, Renderer
from sim.rules import StepContext, TaskMonitor
from sim.tasks import task_index
from sim.world import World

CONTROL_PERIOD = 0.05  # s: the app's 20 Hz control loop
START_JITTER_XY = 0.25  # m
START_JITTER_YAW = 0.2  # rad
START_CLEARANCE = 0.35  # m from the robot centre to the nearest obstacle at a jittered start
REROUTE_CLEARANCE = 0.4  # m: where a forgiven collision puts the robot back
REROUTE_LOOKBACK = 1.0  # s: and at least this long ago on its own trail


@dataclass(frozen=True)
class StepInfo:
    done: bool
    success: bool
    failure_reason: str | None
    environment: str | None
    pose: tuple[float, float, float]
    t: float
    collisions: int
    collided: bool = False  # this step
    rerouted: bool = False  # this step: moved back to free space after a forgiven collision

    def to_dict(self) -> dict:
        return asdict(self)


def as_world(map_: MapSpec | World | str | Path) -> World:
    if isinstance(map_, World):
        return map_
    return World(map_ if isinstance(map_, MapSpec) else load_map(map_))


def start_pose(world: World, task: str, seed: int | None) -> tuple[float, float, float]:
    """One of the map's start poses for the task, picked and jittered by the seed.

    Seed None gives the first start, unjittered. A jittered pose is kept only if it is
    in free space and in the same region as the listed start.
    """
    starts = world.spec.starts[task]
    if seed is None:
        return tuple(starts[0])
    rng = np.random.default_rng(seed)
    x0, y0, yaw0 = starts[int(rng.integers(len(starts)))]
    region = world.region_at(x0, y0)
    for _ in range(20):
        x = x0 + rng.uniform(-START_JITTER_XY, START_JITTER_XY)
        y = y0 + rng.uniform(-START_JITTER_XY, START_JITTER_XY)
        yaw = float(wrap_angle(yaw0 + rng.uniform(-START_JITTER_YAW, START_JITTER_YAW)))
        if world.region_at(x, y) is region and world.clearance_at(x, y) >= START_CLEARANCE:
            return (float(x), float(y), yaw)
    return (x0, y0, yaw0)


class VecEnv:
    """N simulated robots on one map. Observations are (N, H, W, 3) uint8, or None when
    rendering is off (the scripted expert needs no pixels); with `binning=2` each camera of
    width x height reads out 2x2 blocks as one pixel (sim/render.py), so H, W are half."""

    def __init__(self, map_: MapSpec | World | str | Path, n: int, width: int = 320,
                 height: int = 240, dt: float = CONTROL_PERIOD, render: bool = True,
                 binning: int = 1):
        if n < 1:
            raise ValueError(f"need at least one environment, got {n}")
        self.world = as_world(map_)
        self.n, self.dt = n, dt
        self.renderer = Renderer(self.world, width, height, binning=binning) if render else None
        self._obs = (np.zeros((n, height // binning, width // binning, 3), dtype=np.uint8)
                     if render else None)
        self.poses = np.zeros((n, 3))
        self.t = np.zeros(n)
        self.collisions = np.zeros(n, dtype=np.int64)
        self.done = np.ones(n, dtype=bool)
        self._contact = np.zeros(n, dtype=bool)
        self.tasks: list[str | None] = [None] * n
        self._monitors: list[TaskMonitor | None] = [None] * n
        self._start_regions: list[Region | None] = [None] * n
        self._last_env: list[str | None] = [None] * n
        self._trails: list[list[tuple[float, float, float]]] = [[] for _ in range(n)]
        self._last_info: list[StepInfo | None] = [None] * n
        self._own_renderers: dict[int, Renderer] = {}  # robots that see the floor their own way
        self._pool: ThreadPoolExecutor | None = None

    def set_look(self, spec: MapSpec | None = None, look: Look = DEFAULT_LOOK,
                 robot: int | None = None) -> None:
        """Render from now on with `spec`'s materials (the same floor: physics and task rules
        keep this env's world) and `look`; no arguments: the floor as it is. With `robot`,
        only that robot sees it (collection's per-episode appearance); the others keep theirs."""
        if self.renderer is None:
            return
        r = self.renderer
        made = Renderer(spec or self.world.spec, r.width, r.height, look, r.binning)
        if robot is None:
            self.renderer, self._own_renderers = made, {}
        else:
            self._own_renderers[robot] = made

    # -- episodes ----------------------------------------------------------------------
    def reset_one(self, i: int, task: str | None, seed: int | None = None,
                  pose: tuple[float, float, float] | None = None) -> None:
        """Start robot i on `task` (None: free driving, no rules) at a seeded start pose."""
        if task is not None:
            task_index(task)  # ValueError for an unknown name
        if pose is None:
            if task is None:
                raise ValueError("free driving needs a pose")
            pose = start_pose(self.world, task, seed)
        x, y, yaw = (float(v) for v in pose)
        self.poses[i] = (x, y, yaw)
        self.t[i] = 0.0
        self.collisions[i] = 0
        self.done[i] = False
        self._contact[i] = False
        self.tasks[i] = task
        region = self.world.region_at(x, y)
        self._start_regions[i] = region
        self._last_env[i] = region.kind if region else None
        self._trails[i] = [(x, y, yaw)]
        monitor = TaskMonitor(task) if task else None
        if monitor:
            monitor.reset(self.world, x, y, region)
        self._monitors[i] = monitor
        self._last_info[i] = self._info(i, False, None, False, False)

    def reset(self, tasks: list[str] | str, seeds: list[int | None] | int | None = None):
        tasks = [tasks] * self.n if isinstance(tasks, str) else list(tasks)
        if seeds is None or isinstance(seeds, int):
            seeds = [None if seeds is None else seeds + i for i in range(self.n)]
        for i, (task, seed) in enumerate(zip(tasks, seeds, strict=True)):
            self.reset_one(i, task, seed)
        return self.observe()

    def observe(self, robots: np.ndarray | None = None) -> np.ndarray | None:
        """Every robot's camera (or only `robots`'); a finished robot keeps its last frame
        (it is not drawn). Robots that share the env's look are drawn by one call spread over
        numba's threads, robots with their own look on a thread pool each."""
        if self.renderer is None:
            return None
        which = np.flatnonzero(~self.done) if robots is None else np.asarray(robots, dtype=np.int64)
        own = [i for i in which if i in self._own_renderers]
        shared = which if not own else np.setdiff1d(which, own)
        if len(shared):
            self.renderer.render_many(self.poses, self._obs, shared)
        if own:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(numba.get_num_threads(), "render")
            list(self._pool.map(lambda i: self._own_renderers[i].render(self.poses[i], self._obs[i]),
                                own))
        return self._obs

    # -- stepping ----------------------------------------------------------------------
    def step(self, actions) -> tuple[np.ndarray | None, list[StepInfo]]:
        """Advance every running robot by one control period. Finished robots stay put
        and keep reporting their final info until reset."""
        a = _as_action_array(actions, self.n)
        live = ~self.done
        new_poses, blocked = step_poses(self.world, self.poses[live], a[live], self.dt)
        self.poses[live] = new_poses
        self.t[live] += self.dt
        hit = np.zeros(self.n, dtype=bool)
        hit[live] = blocked
        region_idx = self.world.region_index(self.poses[:, 0], self.poses[:, 1])
        for i in np.flatnonzero(live):
            # a collision is the moment of contact, not every step spent pushing against it
            new_collision = bool(hit[i] and not self._contact[i])
            self._contact[i] = hit[i]
            if new_collision:
                self.collisions[i] += 1
            region = self.world.regions[region_idx[i]] if region_idx[i] >= 0 else None
            if region is not None:
                self._last_env[i] = region.kind
            x, y, yaw = self.poses[i]
            self._trails[i].append((float(x), float(y), float(yaw)))
            verdict_done, success, reason, rerouted = False, False, None, False
            monitor = self._monitors[i]
            if monitor:
                ctx = StepContext(self.world, float(x), float(y), float(self.t[i]), region,
                                  self._start_regions[i], new_collision, int(self.collisions[i]))
                v = monitor.check(ctx)
                verdict_done, success, reason = v.done, v.success, v.failure_reason
                if v.reroute:
                    self._reroute(i)
                    self._contact[i] = False
                    rerouted = True
            self.done[i] = verdict_done
            info = self._info(i, bool(hit[i]), reason, success, rerouted)
            self._last_info[i] = info
        return self.observe(), list(self._last_info)

    def _reroute(self, i: int) -> None:
        """Put robot i back on its trail, at least REROUTE_LOOKBACK s ago, in free space."""
        trail = self._trails[i]
        back = int(round(REROUTE_LOOKBACK / self.dt))
        for x, y, yaw in reversed(trail[: max(1, len(trail) - back)]):
            if self.world.clearance_at(x, y) >= REROUTE_CLEARANCE:
                self.poses[i] = (x, y, yaw)
                break
        else:
            self.poses[i] = trail[0]
        trail.append(tuple(float(v) for v in self.poses[i]))

    def _info(self, i, collided, reason, success, rerouted) -> StepInfo:
        x, y, yaw = self.poses[i]
        return StepInfo(done=bool(self.done[i]), success=success, failure_reason=reason,
                        environment=self._last_env[i], pose=(float(x), float(y), float(yaw)),
                        t=round(float(self.t[i]), 9), collisions=int(self.collisions[i]),
                        collided=collided, rerouted=rerouted)

    def trail(self, i: int) -> np.ndarray:
        return np.asarray(self._trails[i])

    def environment(self, i: int) -> str | None:
        """The environment label robot i is in now (the last region it was inside)."""
        return self._last_env[i]


class SimEnv:
    """One simulated robot: `reset(task, seed) -> obs`, `step(action) -> (obs, info)`."""

    def __init__(self, map_: MapSpec | World | str | Path, width: int = 320, height: int = 240,
                 dt: float = CONTROL_PERIOD, render: bool = True):
        self._vec = VecEnv(map_, 1, width, height, dt, render)
        self.world = self._vec.world

    @property
    def pose(self) -> tuple[float, float, float]:
        return tuple(float(v) for v in self._vec.poses[0])

    @property
    def environment(self) -> str | None:
        return self._vec.environment(0)

    @property
    def dt(self) -> float:
        return self._vec.dt

    @property
    def task(self) -> str | None:
        return self._vec.tasks[0]

    @property
    def renderer(self) -> Renderer | None:
        return self._vec.renderer

    def set_look(self, spec: MapSpec | None = None, look: Look = DEFAULT_LOOK) -> None:
        self._vec.set_look(spec, look)

    def reset(self, task: str | None, seed: int | None = None,
              pose: tuple[float, float, float] | None = None):
        self._vec.reset_one(0, task, seed, pose)
        obs = self._vec.observe()
        return None if obs is None else obs[0]

    def step(self, action: Action | tuple[float, float]) -> tuple[np.ndarray | None, StepInfo]:
        obs, infos = self._vec.step([action])
        return (None if obs is None else obs[0]), infos[0]

    def trail(self) -> np.ndarray:
        return self._vec.trail(0)


def _as_action_array(actions, n: int) -> np.ndarray:
    """Actions as (n, 2) [steering, throttle], clipped to [-1, 1]; NaN is refused."""
    rows = [(a.steering, a.throttle) if isinstance(a, Action) else tuple(a) for a in actions]
    arr = np.asarray(rows, dtype=np.float64).reshape(-1, 2)
    if arr.shape[0] != n:
        raise ValueError(f"expected {n} actions, got {arr.shape[0]}")
    if not np.isfinite(arr).all():
        raise ValueError("actions must be finite numbers")
    return np.clip(arr, -1.0, 1.0)
