"""Spread starts for collection: the goal tasks start anywhere in their start region,
heading along the expert's way, the expert still reaches the goal from every one, the
same seed gives the same start, and the traverse tasks keep the map's starts."""

import math

import numpy as np
import pytest

from sim.env import VecEnv, as_world, start_pose
from sim.expert import make_expert
from sim.spread_starts import collection_start, spread_start

SEEDS = range(6)


def _drive_expert(world, task, poses):
    """The expert from each pose, all at once; each episode's (success, seconds)."""
    env = VecEnv(world, len(poses), render=False)
    experts = []
    for i, (pose, seed) in enumerate(zip(poses, SEEDS)):
        env.reset_one(i, task, pose=pose)
        experts.append(make_expert(world, task, seed))
        experts[-1].reset(pose)
    done = {}
    while len(done) < len(poses):
        actions = np.array([(a.steering, a.throttle) for a in
                            (ex.act(tuple(env.poses[i])) for i, ex in enumerate(experts))])
        _, infos = env.step(actions)
        done.update({i: (info.success, info.t) for i, info in enumerate(infos)
                     if info.done and i not in done})
    return [done[i] for i in range(len(poses))]


@pytest.mark.parametrize("floor", ["floor3", "l"])
@pytest.mark.parametrize("task, kind", [("to_classroom", "hallway"), ("to_hallway", "classroom")])
def test_goal_tasks_start_across_their_region_and_the_expert_reaches_the_goal(floor, task, kind,
                                                                              l_world):
    world = l_world if floor == "l" else as_world(floor)
    poses = [spread_start(world, task, s) for s in SEEDS]
    assert all(world.region_at(x, y).kind == kind for x, y, _ in poses)
    assert len({(round(x, 1), round(y, 1)) for x, y, _ in poses}) == len(poses)  # spread out
    table1 = [start_pose(world, task, s) for s in SEEDS]
    assert all(math.dist(p[:2], q[:2]) > 0.5 for p, q in zip(poses, table1))
    results = _drive_expert(world, task, poses)
    assert all(ok for ok, _ in results), results


def test_spread_to_classroom_episodes_are_shorter_than_table1_ones():
    world = as_world("floor3")
    spread = _drive_expert(world, "to_classroom", [spread_start(world, "to_classroom", s) for s in SEEDS])
    table1 = _drive_expert(world, "to_classroom", [start_pose(world, "to_classroom", s) for s in SEEDS])
    assert np.mean([t for _, t in spread]) < 0.7 * np.mean([t for _, t in table1])


def test_the_same_seed_gives_the_same_start_and_traverse_tasks_keep_the_maps():
    world = as_world("floor3")
    assert spread_start(world, "to_hallway", 7) == spread_start(world, "to_hallway", 7)
    assert spread_start(world, "to_hallway", 7) != spread_start(world, "to_hallway", 8)
    for task in ("traverse_hallway", "traverse_classroom"):
        assert collection_start(world, task, 3, "spread") == start_pose(world, task, 3)
    assert collection_start(world, "to_classroom", 3, "table1") == start_pose(world, "to_classroom", 3)
    mixed = [collection_start(world, "to_classroom", s, "mixed") for s in range(4)]
    assert mixed[0::2] == [start_pose(world, "to_classroom", s) for s in (0, 2)]
    assert mixed[1::2] == [spread_start(world, "to_classroom", s) for s in (1, 3)]
    assert collection_start(world, "traverse_hallway", 1, "mixed") == start_pose(world, "traverse_hallway", 1)
    with pytest.raises(ValueError, match="unknown starts"):
        collection_start(world, "to_classroom", 3, "everywhere")
