"""Top-down map image with the robot and a path, for docs and the UI (Pillow drawing)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from sim.mapfile import Box, Cylinder, MapSpec
from sim.world import ROBOT_RADIUS

MARGIN = 0.5  # m around the map's bounds
PATH_COLOR = (255, 80, 60)
REACHED_COLOR = (60, 220, 90)
FAILED_COLOR = (240, 50, 50)
BACKGROUND = (28, 28, 32)


def draw_topdown(spec: MapSpec, pose=None, path=None, scale: float = 20.0,
                 start_poses: bool = False) -> Image.Image:
    """The map seen from above at `scale` pixels per metre (y up), optionally with the
    robot at `pose` (x, y, yaw), a path (an (N, 2+) array of positions) and the starts."""
    xmin, ymin, xmax, ymax = spec.bounds()
    xmin, ymin, xmax, ymax = xmin - MARGIN, ymin - MARGIN, xmax + MARGIN, ymax + MARGIN
    w, h = int(math.ceil((xmax - xmin) * scale)), int(math.ceil((ymax - ymin) * scale))
    img = Image.new("RGB", (w, h), BACKGROUND)
    d = ImageDraw.Draw(img)
    px = _projection(spec, scale)

    for r in spec.regions:
        d.polygon([px(p) for p in r.polygon], fill=tuple(spec.materials[r.floor].color))
    for ob in spec.obstacles:
        color = tuple(spec.materials[ob.material].color)
        if isinstance(ob, Box):
            d.polygon([px(p) for p in ob.corners()], fill=color, outline=(20, 20, 20))
        elif isinstance(ob, Cylinder):
            (cx, cy), rr = px(ob.center), ob.radius * scale
            d.ellipse([cx - rr, cy - rr, cx + rr, cy + rr], fill=color, outline=(20, 20, 20))
    line_w = max(2, int(0.12 * scale))
    for wall in spec.walls:
        d.line([px(wall.start), px(wall.end)], fill=tuple(spec.materials[wall.material].color),
               width=line_w)
        d.line([px(wall.start), px(wall.end)], fill=(15, 15, 15), width=max(1, line_w // 3))
    for r in spec.regions:
        if r.door:
            d.line([px(r.door.start), px(r.door.end)], fill=(80, 200, 120), width=max(1, line_w // 2))
    if start_poses:
        for poses in spec.starts.values():
            for x, y, yaw in poses:
                _robot(d, px, (x, y, yaw), scale, (250, 200, 60))
    if path is not None and len(path) > 1:
        pts = [px(p) for p in np.asarray(path)[:, :2]]
        d.line(pts, fill=PATH_COLOR, width=max(1, int(0.06 * scale)))
    if pose is not None:
        _robot(d, px, pose, scale, (255, 255, 255))
    return img


def draw_trials(spec: MapSpec, trials, scale: float = 20.0) -> Image.Image:
    """The map with every trial's path (`sim.trials.TrialResult`s with a path), green where
    it reached its goal, red where it failed, with a cross where a failed one ended: where
    the failures of a task cluster on a floor, from which starts, against what."""
    img = draw_topdown(spec, scale=scale)
    px = _projection(spec, scale)
    d = ImageDraw.Draw(img)
    for r in sorted(trials, key=lambda r: r.success):  # the reached ones on top
        if len(r.path) < 2:
            continue
        color = REACHED_COLOR if r.success else FAILED_COLOR
        d.line([px(p) for p in r.path[:, :2]], fill=color, width=max(1, int(0.05 * scale)))
        _robot(d, px, r.path[0], scale, (250, 200, 60))
        if not r.success:
            (cx, cy), k = px(r.path[-1]), 0.25 * scale
            for sign in (1, -1):
                d.line([(cx - k, cy - sign * k), (cx + k, cy + sign * k)], fill=FAILED_COLOR,
                       width=max(1, int(0.08 * scale)))
    return img


def save_traces(spec: MapSpec, trials, folder, stem: str) -> list[Path]:
    """`draw_trials` of each task's trials on this floor, as folder/STEM-TASK.png."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    stem = "".join(c if c.isalnum() or c in "-_" else "_" for c in stem)
    out = []
    for task in dict.fromkeys(r.task for r in trials):
        out.append(folder / f"{stem}-{task}.png")
        draw_trials(spec, [r for r in trials if r.task == task]).save(out[-1])
    return out


def draw_path(path, size: int = 360) -> Image.Image:
    """A path alone (no map: a real robot's odometry), fitted to a `size` square, y up."""
    img = Image.new("RGB", (size, size), BACKGROUND)
    if len(path) > 1:
        xs, ys = [p[0] for p in path], [p[1] for p in path]
        k = (size - 20) / max(max(xs) - min(xs), max(ys) - min(ys), 1e-6)
        pts = [(10 + (x - min(xs)) * k, size - 10 - (y - min(ys)) * k) for x, y, *_ in path]
        ImageDraw.Draw(img).line(pts, fill=PATH_COLOR, width=2)
    return img


def _projection(spec: MapSpec, scale: float):
    """Map metres to the picture's pixels: MARGIN around the bounds, y up."""
    xmin, _, _, ymax = spec.bounds()

    def px(p):
        return ((p[0] - xmin + MARGIN) * scale, (ymax + MARGIN - p[1]) * scale)
    return px


def _robot(d: ImageDraw.ImageDraw, px, pose, scale, color) -> None:
    x, y, yaw = pose
    cx, cy = px((x, y))
    r = ROBOT_RADIUS * scale
    d.ellipse([cx - r, cy - r, cx + r, cy + r], fill=color, outline=(0, 0, 0))
    hx, hy = px((x + 1.8 * ROBOT_RADIUS * math.cos(yaw), y + 1.8 * ROBOT_RADIUS * math.sin(yaw)))
    d.line([(cx, cy), (hx, hy)], fill=(0, 0, 0), width=max(1, int(0.05 * scale)))
