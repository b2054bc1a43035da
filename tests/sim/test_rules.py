"""Each failure rule of each task (paper Table I) in a constructed scenario."""

import math

import pytest

from sim.actions import Action

NORTH, SOUTH, EAST = math.pi / 2, -math.pi / 2, 0.0
FORWARD, STAND = Action(0.0, 1.0), Action(0.0, 0.0)


def drive(env, task, pose, action=FORWARD, max_s=130.0):
    env.reset(task, pose=pose)
    infos = []
    for _ in range(int(max_s / env.dt)):
        _, info = env.step(action)
        infos.append(info)
        if info.done:
            break
    return infos


def test_traverse_hallway_fails_on_entering_a_classroom(straight_env):
    last = drive(straight_env, "traverse_hallway", (6.6, 2.0, NORTH))[-1]
    assert last.done and not last.success
    assert last.failure_reason == "entered_classroom"
    assert last.environment == "classroom"


def test_traverse_hallway_fails_on_any_collision(straight_env):
    last = drive(straight_env, "traverse_hallway", (11.0, 0.6, EAST))[-1]
    assert last.failure_reason == "collision" and last.collisions == 1


def test_traverse_hallway_succeeds_by_lasting_60_s(straight_env):
    infos = drive(straight_env, "traverse_hallway", (1.0, 1.5, EAST), STAND)
    assert infos[-1].success and infos[-1].t == pytest.approx(60.0)
    assert not any(i.done for i in infos[:-1])


def test_traverse_classroom_forgives_the_first_collision_not_the_second(straight_env):
    infos = drive(straight_env, "traverse_classroom", (8.0, 7.5, EAST))  # east wall ahead
    first = next(i for i in infos if i.collided)
    assert first.rerouted and not first.done and first.collisions == 1
    assert straight_env.world.clearance_at(*first.pose[:2]) >= 0.4  # back in free space
    last = infos[-1]
    assert last.done and last.failure_reason == "second_collision" and last.collisions == 2


def test_traverse_classroom_fails_on_leaving(straight_env):
    last = drive(straight_env, "traverse_classroom", (6.6, 3.8, SOUTH))[-1]
    assert last.failure_reason == "left_classroom" and last.environment == "hallway"


def test_traverse_classroom_succeeds_by_lasting_30_s(straight_env):
    last = drive(straight_env, "traverse_classroom", (6.6, 4.0, NORTH), STAND)[-1]
    assert last.success and last.t == pytest.approx(30.0)


def test_to_classroom_succeeds_inside_a_classroom(straight_env):
    last = drive(straight_env, "to_classroom", (6.6, 1.5, NORTH))[-1]
    assert last.success and last.environment == "classroom"


def test_to_classroom_fails_after_passing_the_two_nearest_classrooms(straight_env):
    infos = drive(straight_env, "to_classroom", (1.0, 1.8, EAST))
    last = infos[-1]
    assert last.failure_reason == "passed_two_classrooms"
    # it drove past A (door at x 6-7.2) and B (x 16-17.2), and failed a metre past B
    assert 18.2 < last.pose[0] < 18.5


def test_to_classroom_may_enter_the_second_nearest(straight_env):
    env = straight_env
    env.reset("to_classroom", pose=(1.0, 1.8, EAST))
    while env.pose[0] < 16.6:  # drive past A ...
        _, info = env.step(FORWARD)
    for _ in range(7):  # ... turn north in place ...
        _, info = env.step(Action(1.0, 0.0))
    while not info.done:  # ... and into B
        _, info = env.step(FORWARD)
    assert info.success, info


def test_to_classroom_fails_on_collision_and_timeout(straight_env):
    assert drive(straight_env, "to_classroom", (11.0, 0.6, EAST))[-1].failure_reason == "collision"
    last = drive(straight_env, "to_classroom", (1.0, 1.5, EAST), STAND)[-1]
    assert last.failure_reason == "timeout" and last.t == pytest.approx(120.0)


def test_to_hallway_succeeds_in_the_hallway(straight_env):
    last = drive(straight_env, "to_hallway", (6.6, 5.0, SOUTH))[-1]
    assert last.success and last.environment == "hallway"


def test_to_hallway_gets_a_second_chance_then_fails(straight_env):
    infos = drive(straight_env, "to_hallway", (8.0, 7.5, EAST))
    assert sum(i.rerouted for i in infos) == 1
    assert infos[-1].failure_reason == "second_collision"


def test_to_hallway_times_out_after_60_s(straight_env):
    last = drive(straight_env, "to_hallway", (6.6, 5.0, SOUTH), STAND)[-1]
    assert last.failure_reason == "timeout" and last.t == pytest.approx(60.0)


def test_rules_work_on_an_l_shaped_map(l_world):
    from sim.env import SimEnv

    env = SimEnv(l_world, render=False)
    # R2's door faces west onto the hallway's north arm: drive west through it
    last = drive(env, "to_classroom", (18.5, 7.6, math.pi))[-1]
    assert last.success
