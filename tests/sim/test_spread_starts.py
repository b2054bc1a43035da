"""Spread starts for collection: the goal tasks start anywhere in their start region,
heading along the expert's way, the expert still reaches the goal from every one, the
same seed gives the same start, and the traverse tasks keep the map's starts. Passing
starts: on a T floor, to_classroom's spread starts drive past the side branch."""

import math

import numpy as np
import pytest

from sim.env import VecEnv, as_world, start_pose
from sim.expert import make_expert
from sim.generate import floor_for_seed
from sim.mapfile import parse_map
from sim.spread_starts import PASS_REACH, collection_start, passing_start, spread_start
from sim.world import World

SEEDS = range(6)


def _drive_expert(world, task, poses, tracks=None):
    """The expert from each pose, all at once; each episode's (success, seconds). With
    `tracks` (a list), each episode's poses are appended to it."""
    env = VecEnv(world, len(poses), render=False)
    experts = []
    for i, (pose, seed) in enumerate(zip(poses, SEEDS)):
        env.reset_one(i, task, pose=pose)
        experts.append(make_expert(world, task, seed))
        experts[-1].reset(pose)
    done = {}
    if tracks is not None:
        tracks.extend([tuple(p)] for p in poses)
    while len(done) < len(poses):
        if tracks is not None:
            for i in set(range(len(poses))) - set(done):
                tracks[-len(poses) + i].append(tuple(env.poses[i]))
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


@pytest.fixture(scope="module")
def t_world() -> World:
    """A generated T floor whose side branch (south of a 2.2 m hallway, at x 12.9 to 14.8)
    lies between the to_classroom start and the first door (19.8 m): the kind of floor
    on which a policy trained on `mixed` starts turned into the branch."""
    world = World(parse_map(floor_for_seed(2005)))
    assert [r.id for r in world.regions if r.kind == "hallway"] == ["hall", "branch"]
    return world


def test_passing_starts_drive_past_the_side_branch_to_a_classroom(t_world):
    branch = next(r for r in t_world.regions if r.id == "branch")
    poses = [passing_start(t_world, "to_classroom", s) for s in SEEDS]
    assert len(set(poses)) == len(poses)
    assert all(t_world.region_at(x, y).id == "hall" for x, y, _ in poses)
    tracks: list = []
    results = _drive_expert(t_world, "to_classroom", poses, tracks)
    assert all(ok for ok, _ in results), results
    for track in tracks:
        gaps = [_distance_to(branch, x, y) for x, y, _ in track]
        assert gaps[0] > PASS_REACH  # it starts away from the opening ...
        assert min(gaps) < PASS_REACH  # ... drives up to it ...
        assert all(t_world.region_at(x, y) is not branch for x, y, _ in track)  # ... and past
    spread = [spread_start(t_world, "to_classroom", s) for s in SEEDS]
    assert all(x > branch.polygon[1][0] for x, _, _ in spread)  # spread ones: all past it


def _distance_to(region, x, y) -> float:
    xs, ys = zip(*region.polygon)
    dx = max(min(xs) - x, 0.0, x - max(xs))
    dy = max(min(ys) - y, 0.0, y - max(ys))
    return math.hypot(dx, dy)


def test_passing_spreads_half_the_episodes_of_every_floor_and_falls_back_without_an_opening(
        t_world, l_world):
    # episode k of a task goes to floor k mod floors: with 16 floors, floor 0 gets the
    # even seeds only, and `mixed` gave it Table I starts only
    seeds = range(0, 16 * 12, 16)
    kinds = [collection_start(t_world, "to_classroom", s, "passing")
             == start_pose(t_world, "to_classroom", s) for s in seeds]
    assert 3 <= sum(kinds) <= 9, kinds
    assert all(collection_start(t_world, "to_classroom", 0, "mixed") ==
               start_pose(t_world, "to_classroom", 0) for _ in range(2))
    spread_seeds = [s for s, table1 in zip(seeds, kinds) if not table1]
    assert [collection_start(t_world, "to_classroom", s, "passing") for s in spread_seeds] == \
        [passing_start(t_world, "to_classroom", s) for s in spread_seeds]
    # to_hallway spreads as `spread` does; a floor with no opening spreads to_classroom too
    for task, world in (("to_hallway", t_world), ("to_classroom", l_world)):
        drawn = [s for s in range(12) if collection_start(world, task, s, "passing")
                 != start_pose(world, task, s)]
        assert drawn and [collection_start(world, task, s, "passing") for s in drawn] == \
            [spread_start(world, task, s) for s in drawn]
    assert collection_start(t_world, "traverse_hallway", 1, "passing") == \
        start_pose(t_world, "traverse_hallway", 1)
