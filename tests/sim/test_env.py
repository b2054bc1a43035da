"""The environment API: seeded resets, step info, and VecEnv equal to N single envs."""

import numpy as np
import pytest

from sim.actions import Action
from sim.env import SimEnv, VecEnv
from sim.tasks import TASKS


def test_reset_returns_the_camera_view_and_is_seeded():
    env = SimEnv("floor3", 64, 48)
    obs = env.reset("to_classroom", seed=7)
    assert obs.shape == (48, 64, 3) and obs.dtype == np.uint8
    pose = env.pose
    env.reset("to_classroom", seed=7)
    assert env.pose == pose
    env.reset("to_classroom", seed=8)
    assert env.pose != pose


def test_jittered_starts_stay_in_free_space_of_the_right_region():
    env = SimEnv("floor1", render=False)
    for task in TASKS:
        for seed in range(20):
            env.reset(task, seed)
            x, y, _ = env.pose
            assert env.world.clearance_at(x, y) >= 0.3
            assert env.world.environment_at(x, y) == ("hallway" if task in (
                "traverse_hallway", "to_classroom") else "classroom")


def test_step_info_has_the_contract_fields():
    env = SimEnv("floor3", render=False)
    env.reset("traverse_hallway", 0)
    obs, info = env.step(Action(0.0, 0.5))
    assert obs is None
    d = info.to_dict()
    for key in ("done", "success", "failure_reason", "environment", "pose", "t", "collisions"):
        assert key in d
    assert d["environment"] == "hallway" and d["t"] == pytest.approx(0.05)


def test_unknown_task_is_refused():
    env = SimEnv("floor3", render=False)
    with pytest.raises(ValueError, match="unknown task 'fly'"):
        env.reset("fly", 0)


def test_vec_env_gives_the_same_results_as_single_envs():
    tasks = ["traverse_hallway", "traverse_classroom", "to_classroom", "to_hallway"]
    seeds = [3, 4, 5, 6]
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.6, 1.0, size=(120, 4, 2))
    vec = VecEnv("floor3", 4, 32, 24)
    vec_obs = [vec.reset(tasks, seeds).copy()]
    vec_infos = []
    for a in actions:
        obs, infos = vec.step([tuple(r) for r in a])
        vec_obs.append(obs.copy())
        vec_infos.append(infos)
    for i in range(4):
        env = SimEnv("floor3", 32, 24)
        assert np.array_equal(env.reset(tasks[i], seeds[i]), vec_obs[0][i])
        for k, a in enumerate(actions):
            if k > 0 and vec_infos[k - 1][i].done:
                break
            obs, info = env.step(tuple(a[i]))
            assert info == vec_infos[k][i]
            assert np.array_equal(obs, vec_obs[k + 1][i])
