"""Appearance randomization: per episode, seeded, the floor's geometry untouched, within
the stated ranges; the plain look comes back exactly when it is switched off."""

import math

import numpy as np
import pytest

from sim.appearance import episode_look, randomized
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


def test_wide_changes_nearly_every_material_where_random_changes_a_third():
    spec = load_map("floor3")

    def changed(appearance):
        """The share of the floor's materials an episode's look changes, over 40 episodes."""
        looks = (randomized(spec, s, appearance)[0] for s in range(40))
        return np.mean([[a.materials[n] != spec.materials[n] for n in spec.materials] for a in looks])

    assert 0.2 < changed("random") < 0.45
    assert changed("wide") > 0.95  # a redrawn colour and pattern can rarely land on the old
    wide, _ = randomized(spec, 7, "wide")
    assert (wide.walls, wide.regions, wide.obstacles, wide.starts) == (spec.walls, spec.regions,
                                                                       spec.obstacles, spec.starts)
    assert episode_look(spec, 7, "wide") == randomized(spec, 7, "wide")
    assert episode_look(spec, 7, "random") == randomized(spec, 7)
    assert episode_look(spec, 7, "fixed") is None
    with pytest.raises(ValueError, match="fixed, random, wide"):
        episode_look(spec, 7, "sometimes")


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
