"""Helpers that write `smil-map/1` geometry: axis-aligned walls with door gaps, boxes and
cylinders, rounded to the millimetre. Used by the floor generator (sim/generate.py) and by
the script that writes the built-in floors (sim/maps/build_maps.py)."""

from __future__ import annotations


def r3(v: float) -> float:
    return round(v, 3)


def hwall(y, x0, x1, material, gaps=()) -> list[dict]:
    """A horizontal wall at y from x0 to x1, with gaps [(a, b), ...] (doors, openings)."""
    return split_wall(((x0, y), (x1, y)), 0, gaps, material)


def vwall(x, y0, y1, material, gaps=()) -> list[dict]:
    return split_wall(((x, y0), (x, y1)), 1, gaps, material)


def split_wall(seg, axis, gaps, material) -> list[dict]:
    lo, hi = sorted((seg[0][axis], seg[1][axis]))
    cuts, cur = [], lo
    for a, b in sorted(gaps):
        if a > cur:
            cuts.append((cur, a))
        cur = max(cur, b)
    if cur < hi:
        cuts.append((cur, hi))
    fixed = seg[0][1 - axis]
    out = []
    for a, b in cuts:
        if r3(a) == r3(b):  # a gap that ends at the wall's end leaves nothing after rounding
            continue
        p0 = [a, fixed] if axis == 0 else [fixed, a]
        p1 = [b, fixed] if axis == 0 else [fixed, b]
        out.append({"from": [r3(v) for v in p0], "to": [r3(v) for v in p1], "material": material})
    return out
