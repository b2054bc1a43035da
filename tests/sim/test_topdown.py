"""The top-down map image shows the map, the robot and its path."""

import numpy as np

from sim.env import as_world
from sim.topdown import draw_topdown


def test_topdown_draws_robot_and_path():
    spec = as_world("floor3").spec
    plain = np.asarray(draw_topdown(spec, scale=10))
    xmin, ymin, xmax, ymax = spec.bounds()
    assert plain.shape == (int(np.ceil((ymax - ymin + 1) * 10)), int(np.ceil((xmax - xmin + 1) * 10)), 3)
    path = np.array([[2.0, 1.5], [10.0, 1.5], [14.8, 2.5]])
    img = np.asarray(draw_topdown(spec, pose=(10.0, 1.5, 0.0), path=path, scale=10))
    changed = np.any(img != plain, axis=2)
    assert changed.sum() > 50
    # the robot is white at its position: x 10 m -> px (10 - xmin + 0.5) * 10
    px, py = int((10.0 - xmin + 0.5) * 10), int((ymax + 0.5 - 1.5) * 10)
    assert img[py, px - 1].min() > 200
