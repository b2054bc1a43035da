"""Appearance randomization: per episode, seeded, the floor's geometry untouched, within
the stated ranges; the plain look comes back exactly when it is switched off."""

import math

import numpy as np

from sim.appearance import randomized
from sim.env import SimEnv
from sim.mapfile import load_map
from sim.render import CAMERA_HEIGHT, HFOV


def test_a_seed_gives_one_appearance_and_the_floor_stays_the_floor():
    spec = load_map("floor3")
    a, look_a = randomized(spec, 5)
    b, look_b = randomized(spec, 5)
    assert (a, look_a) == (b, look_b)
    assert (a.walls, a.regions, a.obstacles, a.starts) == (spec.walls, spec.regions, spec.obstacles,
                                                           spec.starts)
    looks = [randomized(spec, s)[1] for s in range(200)]
    assert all(abs(lk.camera_height - CAMERA_HEIGHT) <= 0.03 for lk in looks)
    assert all(abs(lk.hfov - HFOV) <= math.radians(5) + 1e-9 for lk in looks)
    assert all(0.75 <= lk.brightness <= 1.25 and 0.8 <= lk.contrast <= 1.2 for lk in looks)
    swapped = [sum(a.materials[n] != spec.materials[n] for n in spec.materials)
               for a, _ in (randomized(spec, s) for s in range(50))]
    assert 0 < np.mean(swapped) < len(spec.materials)


def test_the_camera_sees_another_appearance_and_the_plain_one_comes_back():
    env = SimEnv(load_map("floor1"), 64, 48)
    plain = env.reset("traverse_hallway", None).copy()
    views = []
    for seed in range(3):
        env.set_look(*randomized(env.world.spec, seed))
        views.append(env.reset("traverse_hallway", None).copy())
    assert all(np.abs(v.astype(int) - plain).mean() > 3 for v in views)
    env.set_look()
    assert np.array_equal(env.reset("traverse_hallway", None), plain)
