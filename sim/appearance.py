"""Appearance randomization, per episode, for collection only: the same floor (walls,
doors, furniture, task rules untouched) seen with other materials, light, fog, colour
grading and a camera mounted a little differently. Evaluation renders the floor as it is.

Three ranges (`MATERIAL_RANGES`): "random" recolours a third of the materials (hue anywhere,
saturation and value moved) and gives half of those another pattern; "wide" recolours
every material and draws every pattern anew, so no texture or hue of the training floor
is left to tell a hallway from a classroom; "any" is "wide" with each colour drawn from
the whole range instead of moved from the floor's own (saturation drawn towards the pale
end, as building materials are), so a pale desk against a pale wall, which "wide" never
shows where the floor's desks are saturated, is seen too. All: brightness 0.75 to 1.25,
contrast 0.8 to 1.2, tint ±8 % per channel; the light from any direction; fog 0.03 to
0.12 per metre, its colour dark grey to light grey; camera height within ±3 cm and field
of view within ±5°.
"""

from __future__ import annotations

import colorsys
import dataclasses
import math

import numpy as np

from sim.mapfile import PATTERNS, MapSpec, Material
from sim.render import CAMERA_HEIGHT, HFOV, Look
from sim.tasks import APPEARANCE, check_appearance


@dataclasses.dataclass(frozen=True)
class MaterialRange:
    """How many of a floor's materials one episode's look changes."""

    recolour_share: float  # of the materials, the share recoloured
    repattern_share: float  # of those recoloured, the share given a pattern drawn anew
    whole_range: bool = False  # saturation and value drawn anew, not moved from the floor's own


# Why "wide": with "random" two thirds of floor 3's materials keep their own look in every
# episode, and a network trained there reached floor 3 mirrored in its own materials but
# not in floor 1's (docs/results.md, "Every material anew").
MATERIAL_RANGES: dict[str, MaterialRange | None] = {
    "fixed": None,  # the floor as its map file says
    "random": MaterialRange(recolour_share=1 / 3, repattern_share=0.5),
    "wide": MaterialRange(recolour_share=1.0, repattern_share=1.0),
    # Why "any": a network trained on floor 3's (saturated brown) desks in "random" and
    # "wide" looks found floor 1's classrooms by their desks, and missed them where floor 1's
    # pale desks do not stand out from its pale walls; any other desk colour found them.
    # Collected beside "random" it moved what the misses lean on from the desks to several
    # materials at once, not away (docs/results.md, "What floor 1's classroom is missed by").
    "any": MaterialRange(recolour_share=1.0, repattern_share=1.0, whole_range=True),
}
assert tuple(MATERIAL_RANGES) == APPEARANCE  # sim.tasks names them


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


def swap_materials(spec: MapSpec, rng: np.random.Generator, span: MaterialRange) -> MapSpec:
    """The floor with some materials recoloured or repatterned (geometry untouched)."""
    materials = dict(spec.materials)
    for name in sorted(materials):
        if rng.uniform() >= span.recolour_share:
            continue
        old = materials[name]
        h, s, v = colorsys.rgb_to_hsv(*(c / 255 for c in old.color))
        h = float(rng.uniform(0, 1))
        if span.whole_range:  # u² puts a third of the draws under 0.1: whites, greys, beiges
            s = float(rng.uniform(0, 1) ** 2)
            v = float(rng.uniform(0.15, 1))
        else:
            s = float(np.clip(s + rng.uniform(-0.25, 0.25), 0, 1))
            v = float(np.clip(v + rng.uniform(-0.2, 0.2), 0.15, 1))
        color = tuple(int(round(255 * c)) for c in colorsys.hsv_to_rgb(h, s, v))
        # a share of 1 draws no number for the choice: "random"'s draws stay as they were
        redraw = span.repattern_share >= 1 or rng.uniform() < span.repattern_share
        pattern = str(rng.choice(PATTERNS)) if redraw else old.pattern
        materials[name] = Material(color, pattern)
    return dataclasses.replace(spec, materials=materials)


def borrowed_materials(spec: MapSpec, donor: MapSpec, names: tuple[str, ...] = ()
                       ) -> tuple[MapSpec, tuple[str, ...]]:
    """The floor in the donor's materials: every material name both floors define (or only
    `names`, where given) takes the donor's colour and pattern, geometry untouched. Also the
    names that keep their own look. Splits "the floor's shape" from "its looks" in evaluation."""
    unknown = [n for n in names if n not in spec.materials or n not in donor.materials]
    if unknown:
        raise ValueError(f"{', '.join(unknown)}: not a material of both {spec.name} and "
                         f"{donor.name} (both have: "
                         f"{', '.join(n for n in spec.materials if n in donor.materials) or 'none'})")
    taken = set(names or donor.materials)
    kept = tuple(name for name in spec.materials if name not in taken)
    if len(kept) == len(spec.materials):
        raise ValueError(f"{donor.name} names none of {spec.name}'s materials "
                         f"({', '.join(spec.materials)})")
    materials = {name: m if name in kept else donor.materials[name]
                 for name, m in spec.materials.items()}
    return dataclasses.replace(spec, materials=materials), kept


def randomized(spec: MapSpec, seed: int, appearance: str = "random") -> tuple[MapSpec, Look]:
    """The floor's appearance for one episode, from the episode's seed."""
    span = MATERIAL_RANGES[appearance]
    if span is None:
        raise ValueError(f"appearance {appearance!r} keeps the floor's own look")
    rng = np.random.default_rng([seed, 0xA99E])
    return swap_materials(spec, rng, span), random_look(rng)


def episode_look(spec: MapSpec, seed: int, appearance: str) -> tuple[MapSpec, Look] | None:
    """What `appearance` gives one episode: None for "fixed" (the floor as it is)."""
    if MATERIAL_RANGES[check_appearance(appearance)] is None:
        return None
    return randomized(spec, seed, appearance)
