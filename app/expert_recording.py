"""Expert demonstrations recorded many robots at a time on one floor.

Each demonstration is a (task, seed) pair: the seed picks the start, the expert's own
draws, the DART noise and (with random appearance) how this episode sees the floor, so a
demonstration is the same whether it drives alone or beside others. The robots of a
floor drive in one VecEnv (drawn on every core, each with its own look), a finished robot
takes the next demonstration at once, and each episode is recorded to its own file and
catalogued as soon as it ends. With DART noise the robot executes clip(label + n) and the
clean label is recorded beside it.

Recording here waits for the writer instead of dropping frames: offline there is no
control loop to keep on time, and a demonstration with holes would teach nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np
import simplejpeg

from app.dart_noise import DartNoiser, DartSettings
from sim.appearance import episode_look
from sim.clutter import Arrangement
from sim.env import VecEnv
from sim.expert import make_expert
from sim.mapfile import MapSpec
from sim.spread_starts import collection_start
from sim.tasks import TASK_INDEX
from sim.world import World
from storage.datadir import DataDir
from storage.models import Episode
from storage.recorder import Recorder
from storage.schema import JPEG_QUALITY, Command, EpisodeMeta, FrameRecord

ROBOTS = 8  # at once per floor: enough to keep every core drawing


@dataclass(frozen=True)
class Demo:
    task: str
    seed: int
    clutter: Arrangement | None = None  # None: the floor's own
    doors: str = "square"  # how its expert takes doors (sim/tasks.DOOR_RULES)

    def extra(self) -> dict[str, str]:
        """What the episode's metadata says about the run: its seed, its arrangement's
        (Arrangement.metadata), and its expert's door rule where not the default."""
        doors = {} if self.doors == "square" else {"expert_doors": self.doors}
        return {"seed": str(self.seed), **(self.clutter.metadata() if self.clutter else {}), **doors}


@dataclass
class _Slot:
    demo: Demo
    expert: object
    noiser: DartNoiser
    recorder: Recorder
    start_ns: int
    frames: int = 0


def record_demos(data: DataDir, spec: MapSpec, demos: list[Demo], settings: DartSettings,
                 size: tuple[int, int] = (320, 240), appearance: str = "fixed",
                 robots: int = ROBOTS, on_done: Callable[[Episode], None] | None = None,
                 starts: str = "table1") -> list[Episode]:
    """Drive and record every demonstration on the floor, up to `robots` at once; the
    catalogued episodes in the order they finished. `starts`: the map's Table I starts,
    or `spread` over the goal tasks' start regions (sim/spread_starts.py). Demonstrations
    with a `clutter` seed drive on the floor with its loose obstacles rearranged
    (sim/clutter.py), those of one arrangement together."""
    return [ep for floor, group in by_arrangement(spec, demos)
            for ep in _record_on(data, floor, group, settings, size, appearance, robots, on_done, starts)]


def by_arrangement(spec: MapSpec, runs: list[Demo]) -> list[tuple[MapSpec, list[Demo]]]:
    """The runs grouped by the arrangement of clutter they drive among (sim/clutter.py), each
    group with its floor: one world, and one VecEnv, per arrangement."""
    return [(spec if clutter is None else clutter.apply(spec),
             [d for d in runs if d.clutter == clutter])
            for clutter in dict.fromkeys(d.clutter for d in runs)]


def _record_on(data: DataDir, spec: MapSpec, demos: list[Demo], settings: DartSettings,
               size: tuple[int, int], appearance: str, robots: int,
               on_done: Callable[[Episode], None] | None, starts: str) -> list[Episode]:
    world = World(spec)
    env = VecEnv(world, min(robots, len(demos)), *size)
    period_ns = int(round(env.dt * 1e9))

    def start(i: int, demo: Demo) -> _Slot:
        return _start(data, env, world, i, demo, settings, appearance, starts)

    def step(live: list[int], slots: list, jpegs: list[bytes], _pool) -> np.ndarray:
        poses = {i: tuple(float(v) for v in env.poses[i]) for i in live}
        labels = [slots[i].expert.act(poses[i]) for i in live]
        executed = [slots[i].noiser.perturb(a) for i, a in zip(live, labels)]
        for i, label, ex, jpeg in zip(live, labels, executed, jpegs):
            s = slots[i]
            s.recorder.put(FrameRecord(
                s.start_ns + s.frames * period_ns, jpeg,
                Command(float(label.steering), float(label.throttle), "expert"),
                Command(float(ex.steering), float(ex.throttle), "expert"), s.demo.task,
                TASK_INDEX[s.demo.task], env.environment(i) or "hallway", poses[i],
                settings.noise_record() if s.frames == 0 else None), wait=True)
            s.frames += 1
        actions = np.zeros((env.n, 2))
        actions[live] = [(a.steering, a.throttle) for a in executed]
        return actions

    return drive_pool(data, env, demos, start, step, on_done)


def drive_pool(data: DataDir, env: VecEnv, runs: list, start: Callable[[int, object], object],
               step: Callable[[list[int], list, list[bytes], ThreadPoolExecutor], np.ndarray],
               on_done: Callable[[Episode], None] | None = None) -> list[Episode]:
    """Every run recorded on the env's robots, a finished robot taking the next run at once.
    `start(i, run)` puts robot i at the run's start and returns its slot (with the
    `recorder` of the run's file); each control step, `step(live, slots, jpegs, pool)`
    records the frame of every live robot (its camera image already encoded) and returns
    the actions of all robots. The catalogued episodes, in the order they finished."""
    pending = list(reversed(runs))
    slots: list = [None] * env.n
    done: list[Episode] = []

    def next_run(i: int) -> bool:
        if not pending:
            return False
        slots[i] = start(i, pending.pop())
        return True

    with ThreadPoolExecutor(numba.get_num_threads(), "jpeg") as pool:
        for i in range(env.n):
            next_run(i)
        obs = env.observe()
        while any(s is not None for s in slots):
            live = [i for i, s in enumerate(slots) if s is not None]
            jpegs = list(pool.map(simplejpeg.encode_jpeg, [obs[i] for i in live],
                                  [JPEG_QUALITY] * len(live)))  # before the step redraws obs
            _, infos = env.step(step(live, slots, jpegs, pool))  # draws the robots still driving
            started = _end_finished(data, infos, live, slots, done, on_done, next_run)
            if started:
                obs = env.observe(np.array(started))
    return done


def _end_finished(data: DataDir, infos, live: list[int], slots: list, done: list[Episode],
                  on_done: Callable[[Episode], None] | None,
                  start_next: Callable[[int], bool]) -> list[int]:
    """Close and catalogue the episode of each robot whose episode ended this step (its
    task's outcome, into `done`), and let `start_next(i)` put the next one there (True if
    it did). The robots restarted, to be observed again."""
    started = []
    for i in live:
        info = infos[i]
        if not info.done:
            continue
        ep = data.finish_recording(slots[i].recorder,
                                   "success" if info.success else info.failure_reason)
        done.append(ep)
        if on_done:
            on_done(ep)
        slots[i] = None
        if start_next(i):
            started.append(i)
    return started


def place(env: VecEnv, world: World, i: int, demo: Demo, appearance: str,
          pose: tuple[float, float, float] | None = None):
    """Robot i at the run's start (`pose`, else its Table I start), seeing the floor its
    own way unless the appearance is fixed, and its expert planned from there."""
    env.reset_one(i, demo.task, demo.seed, pose=pose)
    look = episode_look(world.spec, demo.seed, appearance)
    if look is not None:
        env.set_look(*look, robot=i)
    expert = make_expert(world, demo.task, demo.seed, demo.doors)
    expert.reset(tuple(float(v) for v in env.poses[i]))
    return expert


def _start(data: DataDir, env: VecEnv, world: World, i: int, demo: Demo,
           settings: DartSettings, appearance: str, starts: str) -> _Slot:
    """Put robot i at the demonstration's start, with its expert, noise, look and file."""
    expert = place(env, world, i, demo, appearance,
                   collection_start(world, demo.task, demo.seed, starts))
    noiser = DartNoiser()
    noiser.configure(settings, seed=demo.seed)
    start_ns = time.time_ns()
    meta = EpisodeMeta(id=data.new_episode_id(demo.task), task=demo.task,
                       task_index=TASK_INDEX[demo.task], mode="expert", robot="sim",
                       map=world.spec.name, start_time_ns=start_ns,
                       dart_iteration=settings.iteration,
                       extra={**demo.extra(), "appearance": appearance, "starts": starts})
    return _Slot(demo, expert, noiser, data.start_recording(meta, period_s=env.dt), start_ns)
