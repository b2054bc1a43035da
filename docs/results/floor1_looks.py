"""What floor 1's classroom is missed by: to_classroom on floor 1, 10 trials from the
experiment's seed 100000 a row, a JSON line a checkpoint on stdout.

`materials`: in its own materials, in floor 3's (`smil eval --materials-of floor3`), with one
material borrowed from floor 3 (+NAME, the rest its own: `--materials-of floor3:NAME`) and in
floor 3's with one kept (-NAME). `desks`: its desks in other colours (plain): missed because
its pale desks do not stand out from its pale walls, or because they are not floor 3's brown?

    PYTHONPATH=. .venv/bin/python docs/results/floor1_looks.py materials|desks CKPT [CKPT ...]
"""
import dataclasses
import json
import sys

from sim.appearance import borrowed_materials
from sim.env import as_world
from sim.mapfile import Material, load_map
from trainer.evaluate import evaluate, recorded_camera
from trainer.runtime import PolicyRuntime

FLOOR1, FLOOR3 = load_map("floor1"), load_map("floor3")
SHARED = tuple(n for n in FLOOR1.materials if n in FLOOR3.materials)
DESK_COLOURS = {"own_pale": (200, 200, 190), "f3_brown": (160, 110, 60), "dark_blue": (30, 60, 140),
                "green": (40, 130, 70), "near_black": (40, 40, 40), "red": (170, 40, 40),
                "yellow_as_walls": (232, 220, 170), "light_grey": (170, 170, 170)}


def reached(rt, spec, trials=10):
    """The share of `trials` to_classroom trials that reach a classroom on `spec`."""
    rs = evaluate(rt, as_world(spec), trials, 100_000, ("to_classroom",), camera=recorded_camera(rt))
    return sum(r.success for r in rs) / len(rs)


def materials(rt) -> dict:
    out = {"own": reached(rt, FLOOR1), "all_f3": reached(rt, borrowed_materials(FLOOR1, FLOOR3)[0])}
    for n in SHARED:
        out[f"+{n}"] = reached(rt, borrowed_materials(FLOOR1, FLOOR3, (n,))[0])
        others = tuple(m for m in SHARED if m != n)
        out[f"-{n}"] = reached(rt, borrowed_materials(FLOOR1, FLOOR3, others)[0])
    return out


def desks(rt) -> dict:
    return {name: reached(rt, dataclasses.replace(
                FLOOR1, materials={**FLOOR1.materials, "desk": Material(c, "plain")}))
            for name, c in DESK_COLOURS.items()}


if __name__ == "__main__":
    sweep = {"materials": materials, "desks": desks}[sys.argv[1]]
    for ckpt in sys.argv[2:]:
        print(json.dumps({"ckpt": ckpt} | sweep(PolicyRuntime.load(ckpt))), flush=True)
