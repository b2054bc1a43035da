"""Procedural material textures: one square tile per material, repeated every metre."""

from __future__ import annotations

import numpy as np

from sim.mapfile import Material

TILE = 64  # texels per side of a tile
TEXELS_PER_METRE = 64.0  # so a tile spans 1 m of wall or floor


def _plain(base: np.ndarray) -> np.ndarray:
    return np.broadcast_to(base, (TILE, TILE, 3)).astype(np.float64)


def _stripes(base: np.ndarray) -> np.ndarray:
    u = np.arange(TILE)
    band = ((u // (TILE // 8)) % 2).astype(np.float64)  # 12.5 cm bands along the surface
    return base * (1.0 - 0.22 * band)[None, :, None] * np.ones((TILE, 1, 1))


def _bricks(base: np.ndarray) -> np.ndarray:
    v, u = np.mgrid[0:TILE, 0:TILE]
    row = v // 8  # 12.5 cm courses of 25 cm bricks, every other course offset
    mortar = (v % 8 == 0) | (((u + (row % 2) * 8) % 16) == 0)
    shade = 1.0 - 0.06 * ((row * 7 + (u + (row % 2) * 8) // 16 * 3) % 3)  # brick-to-brick variation
    img = base * shade[..., None]
    img[mortar] = np.minimum(base * 1.25 + 20, 255)
    return img


def _checker(base: np.ndarray) -> np.ndarray:
    v, u = np.mgrid[0:TILE, 0:TILE]
    dark = ((u // (TILE // 2)) + (v // (TILE // 2))) % 2  # 50 cm tiles
    img = base * (1.0 - 0.25 * dark)[..., None]
    grout = (u % (TILE // 2) == 0) | (v % (TILE // 2) == 0)
    img[grout] *= 0.8
    return img


def _noise(base: np.ndarray, seed: int) -> np.ndarray:
    # Value noise at two scales, periodic over the tile so repeats are seamless.
    rng = np.random.default_rng(seed)
    out = np.zeros((TILE, TILE))
    for cells, amp in ((8, 0.14), (32, 0.08)):
        grid = rng.uniform(-1, 1, (cells, cells))
        idx = np.arange(TILE) * cells / TILE
        i0 = idx.astype(int)
        fr = idx - i0
        i1 = (i0 + 1) % cells
        a = grid[np.ix_(i0, i0)] * (1 - fr)[None, :] + grid[np.ix_(i0, i1)] * fr[None, :]
        b = grid[np.ix_(i1, i0)] * (1 - fr)[None, :] + grid[np.ix_(i1, i1)] * fr[None, :]
        out += amp * (a * (1 - fr)[:, None] + b * fr[:, None])
    return base * (1.0 + out)[..., None]


def material_tile(material: Material, seed: int = 0) -> np.ndarray:
    """A TILE x TILE x 3 uint8 texture, deterministic for a material and seed."""
    base = np.asarray(material.color, dtype=np.float64)
    makers = {"plain": _plain, "stripes": _stripes, "bricks": _bricks, "checker": _checker,
              "noise": lambda b: _noise(b, seed)}
    return np.clip(makers[material.pattern](base), 0, 255).astype(np.uint8)


def texture_atlas(materials: dict[str, Material]) -> tuple[np.ndarray, dict[str, int]]:
    """All materials' tiles stacked (M, TILE, TILE, 3) and the index of each name."""
    names = list(materials)
    tiles = np.stack([material_tile(materials[n], seed=i + 1) for i, n in enumerate(names)])
    return tiles, {n: i for i, n in enumerate(names)}
