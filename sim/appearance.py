"""Appearance randomization, per episode, for collection only: the same floor (walls,
doors, furniture, task rules untouched) seen with other materials, light, fog, colour
grading and a camera mounted a little differently. Evaluation renders the floor as it is.

Ranges: a third of the materials recoloured (hue anywhere, saturation and value moved)
and half of those given another pattern; brightness 0.75 to 1.25, contrast 0.8 to 1.2,
tint ±8 % per channel; the light from any direction; fog 0.03 to 0.12 per metre, its
colour dark grey to light grey; camera height within ±3 cm and field of view within ±5°.
"""

from __future__ import annotations

import colorsys
import dataclasses
import math

import numpy as np

from sim.mapfile import PATTERNS, MapSpec, Material
from sim.render import CAMERA_HEIGHT, HFOV, Look

SWAP_SHARE = 1 / 3


def random_look(rng: np.random.Generator) -> Look:
    a = float(rng.uniform(0, 2 * math.pi))
    grey = float(rng.uniform(15, 150))
    return Look(camera_height=CAMERA_HEIGHT + float(rng.uniform(-0.03, 0.03)),
                hfov=HFOV + math.radians(float(rng.uniform(-5, 5))),
                fog_per_metre=float(rng.uniform(0.03, 0.12)),
                fog_color=(grey, grey, grey * float(rng.uniform(0.95, 1.1))),
                light=(math.cos(a), math.sin(a)),
                brightness=float(rng.uniform(0.75, 1.25)),
                contrast=float(rng.uniform(0.8, 1.2)),
                tint=tuple(float(v) for v in rng.uniform(0.92, 1.08, 3)))


def swap_materials(spec: MapSpec, rng: np.random.Generator) -> MapSpec:
    """The floor with some materials recoloured or repatterned (geometry untouched)."""
    materials = dict(spec.materials)
    for name in sorted(materials):
        if rng.uniform() >= SWAP_SHARE:
            continue
        old = materials[name]
        h, s, v = colorsys.rgb_to_hsv(*(c / 255 for c in old.color))
        h = float(rng.uniform(0, 1))
        s = float(np.clip(s + rng.uniform(-0.25, 0.25), 0, 1))
        v = float(np.clip(v + rng.uniform(-0.2, 0.2), 0.15, 1))
        color = tuple(int(round(255 * c)) for c in colorsys.hsv_to_rgb(h, s, v))
        pattern = str(rng.choice(PATTERNS)) if rng.uniform() < 0.5 else old.pattern
        materials[name] = Material(color, pattern)
    return dataclasses.replace(spec, materials=materials)


def randomized(spec: MapSpec, seed: int) -> tuple[MapSpec, Look]:
    """The floor's appearance for one episode, from the episode's seed."""
    rng = np.random.default_rng([seed, 0xA99E])
    return swap_materials(spec, rng), random_look(rng)
