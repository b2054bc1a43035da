"""Simulator benchmarks: renderer against the numpy caster, environment step rates."""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from bench import Benchmark, Result, rate
from bench.numpy_caster import NumpyCaster
from sim.dynamics import wrap_angle
from sim.env import SimEnv, VecEnv
from sim.mapfile import load_map, parse_map
from sim.render import Renderer, _bin2
from sim.tasks import TASKS
from sim.world import World

RENDER_TARGETS = {(160, 120): 1000, (320, 240): 300}  # frames/s, issue 2


def crowded_room() -> World:
    """A 12 x 9 m classroom with 24 obstacles of four kinds in front of the camera."""
    obstacles = []
    for i in range(6):
        for j in range(4):
            x, y = 3.0 + 1.5 * i, 1.6 + 1.9 * j
            kind = (i + j) % 4
            if kind == 0:
                obstacles.append({"shape": "box", "center": [x, y], "size": [1.0, 0.5],
                                  "height": 0.75, "material": "desk"})
            elif kind == 1:
                obstacles.append({"shape": "box", "center": [x, y], "size": [0.45, 0.45],
                                  "yaw": 0.4, "height": 0.85, "material": "chair"})
            elif kind == 2:
                obstacles.append({"shape": "cylinder", "center": [x, y], "radius": 0.2,
                                  "height": 0.6, "material": "bin"})
            else:
                obstacles.append({"shape": "cylinder", "center": [x, y], "radius": 0.23,
                                  "height": 1.7, "material": "person"})
    room = [[0, 0], [12, 0], [12, 9], [0, 9]]
    outline = [[5, 0], [0, 0], [0, 9], [12, 9], [12, 0], [6, 0]]  # door gap from x 5 to 6
    walls = [{"from": a, "to": b, "material": "wall"} for a, b in zip(outline, outline[1:])]
    walls += [{"from": [0, -3], "to": [12, -3], "material": "wall"}]
    spec = parse_map({
        "format": "smil-map/1", "name": "bench-room", "wall_height": 2.6,
        "materials": {"wall": {"color": [200, 196, 180], "pattern": "bricks"},
                      "floor": {"color": [100, 110, 140], "pattern": "noise"},
                      "hall": {"color": [150, 150, 150], "pattern": "checker"},
                      "desk": {"color": [160, 110, 60]}, "chair": {"color": [60, 60, 70]},
                      "bin": {"color": [40, 120, 60]}, "person": {"color": [40, 60, 150]}},
        "walls": walls,
        "regions": [{"id": "room", "kind": "classroom", "polygon": room, "floor": "floor",
                     "door": {"from": [5, 0], "to": [6, 0]}},
                    {"id": "hall", "kind": "hallway", "polygon": [[0, -3], [12, -3], [12, 0],
                                                                  [0, 0]], "floor": "hall"}],
        "obstacles": obstacles,
        "starts": {"traverse_hallway": [[6, -1.5, 0]], "traverse_classroom": [[0.8, 4.5, 0]],
                   "to_classroom": [[6, -1.5, 0]], "to_hallway": [[0.8, 4.5, 0]]},
    }, "bench-room")
    return World(spec)


CAMERA_POSE = (0.6, 4.5, 0.0)


def obstacles_in_view(world: World, pose, hfov: float = math.pi / 2) -> int:
    x, y, yaw = pose
    n = 0
    for ob in world.spec.obstacles:
        ang = math.atan2(ob.center[1] - y, ob.center[0] - x) - yaw
        if abs(wrap_angle(ang)) < hfov / 2:
            n += 1
    return n


FLOOR1_POSE = (12.6, -7.4, 0.9)  # a corner of classroom C101, looking across its desks


def bench_render() -> list[Result]:
    """The crowded room (24 obstacles in view) at both sizes, and a whole floor (floor 1:
    every wall and obstacle of the map is a primitive the casters must consider)."""
    room, floor1 = crowded_room(), World(load_map("floor1"))
    out = [_render_result("crowded room", room, CAMERA_POSE, w, h, target)
           for (w, h), target in RENDER_TARGETS.items()]
    out += [_render_result("floor1 classroom", floor1, FLOOR1_POSE, w, h, target)
            for (w, h), target in RENDER_TARGETS.items()]
    return out


def _render_result(scene: str, world: World, pose, w: int, h: int, target: int) -> Result:
    ours = Renderer(world, w, h)
    colors = np.full((len(world.segments), 3), 200)
    base = NumpyCaster(world.segments, colors, w, h)
    poses = [(pose[0], pose[1], pose[2] + 0.01 * math.sin(i)) for i in range(64)]
    it = iter(range(10**9))
    ours_fps = rate(lambda: ours.render(poses[next(it) % 64]))
    base_fps = rate(lambda: base.render(poses[next(it) % 64]))
    return Result(f"sim.render {w}x{h} {scene}", ours_fps, base_fps, "frames/s",
                  "numpy ray-segment caster", target=f">= {target} frames/s",
                  details={"obstacles_in_field_of_view": obstacles_in_view(world, pose),
                           "segments": len(world.segments), "cylinders": len(world.circles)})


def bench_step() -> list[Result]:
    """Robot-steps per second: one SimEnv against 16 robots in one VecEnv."""
    return [_step_result(render) for render in (False, True)]


def _step_result(render: bool, n: int = 16) -> Result:
    action = (0.05, 0.6)
    single = SimEnv("floor3", 160, 120, render=render)
    vec = VecEnv("floor3", n, 160, 120, render=render)
    single.reset("traverse_hallway", 0)
    vec.reset("traverse_hallway", 0)

    def step_single():
        if single.step(action)[1].done:
            single.reset("traverse_hallway", 0)

    def step_vec():
        vec.step([action] * n)
        if vec.done.any():
            vec.reset("traverse_hallway", 0)

    label = "render 160x120" if render else "no render"
    return Result(f"sim.step vec{n} ({label})", rate(step_vec) * n, rate(step_single),
                  "robot-steps/s", f"single SimEnv ({label})")


def bench_binning() -> list[Result]:
    """What evaluation renders for the published recipe's 80 x 60 input: 200 robots' 160 x 120
    cameras read out in 2 x 2 blocks by the renderer (binning=2) against the way it was
    done before, every full frame drawn into one batch and then averaged down by a parallel
    kernel of its own; interleaved blocks, medians."""
    world = World(load_map("floor1"))
    n = 200
    vec = VecEnv(world, n, 160, 120, render=False)
    vec.reset([TASKS[i % len(TASKS)] for i in range(n)], list(range(n)))
    poses, which = vec.poses.copy(), np.arange(n)
    full, binned = Renderer(world, 160, 120), Renderer(world, 160, 120, binning=2)
    frames, small = np.zeros((n, 120, 160, 3), np.uint8), np.zeros((n, 60, 80, 3), np.uint8)

    def before():
        full.render_many(poses, frames, which)
        _box2_batch(frames)

    def now():
        binned.render_many(poses, small, which)

    times = {before: [], now: []}
    for fn in (before, now):
        fn()  # compiles
    for _ in range(7):
        for fn, seen in times.items():
            t = time.perf_counter()
            fn()
            fn()
            seen.append((time.perf_counter() - t) / 2)
    ms = {fn.__name__: float(np.median(seen)) for fn, seen in times.items()}
    return [Result("sim.render 200 robots 160x120 binned to 80x60 (floor 1)", n / ms["now"],
                   n / ms["before"], "frames/s", "full frames, then a 2x2 mean of the batch",
                   details={k: round(1e3 * v, 2) for k, v in ms.items()})]


@numba.njit(cache=True, parallel=True)
def _box2_batch(obs: np.ndarray) -> np.ndarray:
    """Evaluation's 2 x 2 mean before the renderer binned: a second parallel pass over the
    batch of full frames (trainer/evaluate.py at e22b586), the same mean as binning's."""
    n, hh, ww, c = obs.shape
    out = np.empty((n, hh // 2, ww // 2, c), dtype=np.uint8)
    for i in numba.prange(n):
        _bin2(obs[i], out[i])
    return out


BENCHMARKS = [Benchmark("sim.render", bench_render), Benchmark("sim.step", bench_step),
              Benchmark("sim.binning", bench_binning)]
