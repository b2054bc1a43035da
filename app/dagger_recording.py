"""A deployed policy driving the simulator with the scripted expert as its safety driver,
recorded as autonomous episodes (HG-DAgger's data): many robots at a time on one floor.

Each frame records what a served robot records in autonomous mode: the policy's own
command (`/command/policy`), whether the expert had taken over (`/intervention`), and as
the label the expert's command on an intervention frame, the policy's on the others. The
policy sees each frame as training does (the recorded JPEG decoded at its size), in one
batched forward over the robots still driving.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.expert_recording import ROBOTS, Demo, by_arrangement, drive_pool, place
from sim.actions import Action
from sim.env import VecEnv
from sim.mapfile import MapSpec
from sim.safety_driver import SafetyDriver, SafetySettings
from sim.tasks import TASK_INDEX
from sim.world import World
from storage.datadir import DataDir
from storage.images import decode_resize
from storage.models import Episode
from storage.recorder import Recorder
from storage.schema import Command, EpisodeMeta, FrameRecord


@dataclass
class _Slot:
    demo: Demo
    driver: SafetyDriver
    recorder: Recorder
    start_ns: int
    frames: int = 0


def record_corrections(data: DataDir, spec: MapSpec, runs: list[Demo], runtime, iteration: int,
                       checkpoint_id: str, size: tuple[int, int] = (320, 240),
                       appearance: str = "fixed", settings: SafetySettings | None = None,
                       robots: int = ROBOTS, on_done: Callable[[Episode], None] | None = None
                       ) -> list[Episode]:
    """Drive every run (task, seed: the Table I start; clutter: its arrangement) with the
    policy under the expert's watch and record it; the catalogued episodes in the order they
    finished."""
    return [ep for floor, group in by_arrangement(spec, runs)
            for ep in _record_on(data, floor, group, runtime, iteration, checkpoint_id, size,
                                 appearance, settings, robots, on_done)]


def _record_on(data: DataDir, spec: MapSpec, runs: list[Demo], runtime, iteration: int,
               checkpoint_id: str, size: tuple[int, int], appearance: str,
               settings: SafetySettings | None, robots: int,
               on_done: Callable[[Episode], None] | None) -> list[Episode]:
    world = World(spec)
    env = VecEnv(world, min(robots, len(runs)), *size)
    period_ns = int(round(env.dt * 1e9))
    w, h = runtime.width, runtime.height

    def start(i: int, demo: Demo) -> _Slot:
        expert = place(env, world, i, demo, appearance)
        start_ns = time.time_ns()
        meta = EpisodeMeta(id=data.new_episode_id(demo.task), task=demo.task,
                           task_index=TASK_INDEX[demo.task], mode="autonomous", robot="sim",
                           map=world.spec.name, start_time_ns=start_ns,
                           extra={**demo.extra(), "appearance": appearance,
                                  "dagger_iteration": str(iteration),
                                  "checkpoint": checkpoint_id, "safety_driver": "expert"})
        return _Slot(demo, SafetyDriver(world, expert, env.dt, settings),
                     data.start_recording(meta, period_s=env.dt), start_ns)

    def step(live: list[int], slots: list, jpegs: list[bytes], pool) -> np.ndarray:
        seen = np.stack(list(pool.map(decode_resize, jpegs, [w] * len(live), [h] * len(live))))
        proposed = runtime.act_batch(seen, np.array([TASK_INDEX[slots[i].demo.task] for i in live]))
        actions = np.zeros((env.n, 2))
        for i, jpeg, (steer, throttle) in zip(live, jpegs, proposed):
            s = slots[i]
            pose = tuple(float(v) for v in env.poses[i])
            policy = Action(float(steer), float(throttle))
            label, intervening = s.driver.decide(pose, policy)
            # no noise: what the robot executes is the label, the expert's or the policy's
            command = Command(float(label.steering), float(label.throttle),
                              "expert" if intervening else "policy")
            s.recorder.put(FrameRecord(
                s.start_ns + s.frames * period_ns, jpeg, command, command, s.demo.task,
                TASK_INDEX[s.demo.task], env.environment(i) or "hallway", pose,
                policy=Command(policy.steering, policy.throttle, "policy"),
                intervention=intervening), wait=True)
            s.frames += 1
            actions[i] = (label.steering, label.throttle)
        return actions

    return drive_pool(data, env, runs, start, step, on_done)
