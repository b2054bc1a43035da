"""The baseline renderer: a plain vectorised numpy ray-segment caster.

One nearest wall per column (no obstacles drawn over walls, no textures, no cylinders),
flat floor and ceiling, shading by distance. What a first numpy version looks like.
"""

from __future__ import annotations

import math

import numpy as np


class NumpyCaster:
    def __init__(self, segments: np.ndarray, colors: np.ndarray, width: int, height: int,
                 cam_h: float = 0.35, wall_h: float = 2.6):
        self.p = segments[:, :2]
        self.e = segments[:, 2:] - segments[:, :2]
        self.colors = colors.astype(np.float64)
        self.w, self.h = width, height
        self.f = width / 2
        self.cam_h, self.wall_h = cam_h, wall_h
        self.a = (np.arange(width) + 0.5 - width / 2) / self.f
        self.rows = np.arange(height)[:, None] + 0.5

    def render(self, pose) -> np.ndarray:
        x, y, yaw = pose
        fwd = np.array([math.cos(yaw), math.sin(yaw)])
        right = np.array([math.sin(yaw), -math.cos(yaw)])
        d = fwd[None] + self.a[:, None] * right[None]  # (W, 2)
        rel = self.p - np.array([x, y])  # (S, 2)
        den = d[:, None, 0] * self.e[None, :, 1] - d[:, None, 1] * self.e[None, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (rel[None, :, 0] * self.e[None, :, 1] - rel[None, :, 1] * self.e[None, :, 0]) / den
            t = (rel[None, :, 0] * d[:, None, 1] - rel[None, :, 1] * d[:, None, 0]) / den
        s = np.where((t >= 0) & (t <= 1) & (s > 0.02), s, np.inf)
        k = np.argmin(s, axis=1)
        depth = s[np.arange(self.w), k]
        cy = self.h / 2
        top = cy - self.f * (self.wall_h - self.cam_h) / depth
        bot = cy + self.f * self.cam_h / depth
        shade = np.exp(-0.07 * depth)[:, None]
        col = self.colors[k] * shade  # (W, 3)
        wall = (self.rows >= top[None]) & (self.rows < bot[None])  # (H, W)
        bg = np.where(self.rows > cy, 120.0, 210.0)[..., None]  # floor / ceiling
        img = np.where(wall[..., None], col[None], bg[None].repeat(1, 0))
        return img.astype(np.uint8)
