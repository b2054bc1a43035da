"""Appearance randomization: per episode, seeded, the floor's geometry untouched, within
the stated ranges; the plain look comes back exactly when it is switched off."""

import dataclasses
import math

import numpy as np
import pytest

from sim.appearance import borrowed_materials, episode_look, randomized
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
    with pytest.raises(ValueError, match="fixed, random, wide, any"):
        episode_look(spec, 7, "sometimes")


def test_any_shows_the_pale_desks_that_wide_never_gives_a_floor_of_saturated_ones():
    """Floor 3's desks are a saturated brown; floor 1's are nearly white. "wide" moves a
    colour's saturation from the floor's own, so floor 3 never gets floor 1's kind of desk;
    "any" draws it from the whole range."""
    import colorsys

    spec = load_map("floor3")

    def desks(appearance):
        return [colorsys.rgb_to_hsv(*(c / 255 for c in randomized(spec, s, appearance)[0]
                                      .materials["desk"].color)) for s in range(300)]

    def pale(hsv):
        return hsv[1] < 0.1 and hsv[2] > 0.6
    assert not any(map(pale, desks("wide")))
    assert 0.1 < np.mean(list(map(pale, desks("any")))) < 0.4
    drawn = randomized(spec, 3, "any")[0]
    assert (drawn.walls, drawn.obstacles, drawn.starts) == (spec.walls, spec.obstacles, spec.starts)
    assert sum(drawn.materials[n] != spec.materials[n] for n in spec.materials) >= len(spec.materials) - 1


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


def test_a_floor_in_another_floors_materials_keeps_its_shape_and_says_what_kept_its_own():
    floor1, floor3 = load_map("floor1"), load_map("floor3")
    dressed, kept = borrowed_materials(floor1, floor3)
    assert kept == ("pillar", "cabinet", "person_green", "person_yellow")  # floor 3 has none
    for name, m in dressed.materials.items():
        assert m == (floor1.materials[name] if name in kept else floor3.materials[name])
    assert (dressed.walls, dressed.regions, dressed.obstacles, dressed.starts) == (
        floor1.walls, floor1.regions, floor1.obstacles, floor1.starts)
    own = SimEnv(floor1, 64, 48).reset("to_classroom", None)
    seen = SimEnv(dressed, 64, 48).reset("to_classroom", None)
    assert np.abs(seen.astype(int) - own).mean() > 3  # the camera sees floor 3's looks
    desks, kept = borrowed_materials(floor1, floor3, ("desk",))  # only those named
    assert desks.materials["desk"] == floor3.materials["desk"] and "desk" not in kept
    assert all(desks.materials[n] == floor1.materials[n] for n in kept)
    with pytest.raises(ValueError, match="pillar: not a material of both floor1 and floor3"):
        borrowed_materials(floor1, floor3, ("desk", "pillar"))
    stranger = dataclasses.replace(floor3, materials={"marble": floor3.materials["concrete"]})
    with pytest.raises(ValueError, match="names none of floor1's materials"):
        borrowed_materials(floor1, stranger)
