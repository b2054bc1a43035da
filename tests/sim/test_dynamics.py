"""Differential drive with Create 2 limits; collisions stop the robot and are reported."""

import math

import pytest

from sim.actions import Action


def test_full_throttle_is_half_a_metre_per_second(straight_env):
    env = straight_env
    env.reset(None, pose=(2.0, 1.5, 0.0))
    for _ in range(20):  # 1 s at 20 Hz
        _, info = env.step(Action(0.0, 1.0))
    assert info.pose[0] == pytest.approx(2.5, abs=1e-9)
    assert info.pose[1] == pytest.approx(1.5, abs=1e-9)
    assert info.t == pytest.approx(1.0)


def test_positive_steering_turns_left_at_4_5_rad_per_second(straight_env):
    env = straight_env
    env.reset(None, pose=(2.0, 1.5, 0.0))
    _, info = env.step(Action(0.1, 0.0))  # 0.45 rad/s for 0.05 s, in place
    assert info.pose[2] == pytest.approx(0.45 * 0.05)
    assert info.pose[:2] == (2.0, 1.5)
    env.reset(None, pose=(2.0, 1.5, 0.0))
    for _ in range(10):
        _, info = env.step(Action(0.5, 0.5))
    assert info.pose[1] > 1.5  # curved to the left (counter-clockwise)


def test_out_of_range_actions_are_clipped_and_nan_refused(straight_env):
    env = straight_env
    env.reset(None, pose=(2.0, 1.5, 0.0))
    _, info = env.step(Action(0.0, 5.0))
    assert info.pose[0] == pytest.approx(2.025)
    with pytest.raises(ValueError, match="finite"):
        env.step(Action(float("nan"), 0.0))


def test_wall_collision_stops_the_robot_and_is_reported(straight_env):
    env = straight_env
    env.reset(None, pose=(5.0, 0.6, -math.pi / 2))  # facing the south wall, 0.6 m away
    infos = [env.step(Action(0.0, 1.0))[1] for _ in range(40)]
    hit = next(i for i, info in enumerate(infos) if info.collided)
    assert infos[hit].pose[1] >= 0.17 - 1e-9
    assert all(info.pose[1] == infos[hit].pose[1] for info in infos[hit:])  # stopped
    assert infos[-1].collisions == 1  # pushing on does not count again
    _, info = env.step(Action(0.0, -1.0))  # backing away is free
    assert not info.collided and info.pose[1] > infos[-1].pose[1]


@pytest.mark.parametrize("pose", [(11.0, 0.6, 0.0), (6.0, 6.0, 0.0)], ids=["bin", "desk"])
def test_obstacle_collision(straight_env, pose):
    env = straight_env
    env.reset(None, pose=pose)
    for _ in range(60):
        _, info = env.step(Action(0.0, 1.0))
        if info.collided:
            break
    assert info.collided and info.collisions == 1
    assert env.world.clearance_at(*info.pose[:2]) >= env.world.robot_radius
