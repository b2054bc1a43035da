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


def test_a_trace_draws_each_trials_path_green_where_it_reached_red_where_it_failed():
    from sim.env import start_pose
    from sim.topdown import FAILED_COLOR, REACHED_COLOR, draw_trials
    from sim.trials import TrialResult, run_expert_trials

    world = as_world("floor3")
    spec = world.spec
    reached, = run_expert_trials(world, "traverse_hallway", 1, seed=7)
    assert reached.success and np.allclose(reached.path[0], start_pose(world, "traverse_hallway", 7))
    assert len(reached.path) > 100 and abs(reached.path[-1][0] - reached.path[0][0]) > 15  # 60 s of hallway
    failed = TrialResult("traverse_hallway", 8, False, "collision", 3.0, 1,
                         np.array([[20.0, 1.5, 0.0], [24.0, 1.5, 0.0]]))
    img = np.asarray(draw_trials(spec, [reached, failed], scale=10))
    assert img.shape == np.asarray(draw_topdown(spec, scale=10)).shape
    xmin, _, _, ymax = spec.bounds()

    def at(x, y):
        return tuple(img[int((ymax + 0.5 - y) * 10), int((x - xmin + 0.5) * 10)])

    mid = reached.path[len(reached.path) // 2]
    assert at(*mid[:2]) == REACHED_COLOR
    assert at(22.0, 1.5) == FAILED_COLOR and at(24.0, 1.5) == FAILED_COLOR  # its path and its end's cross
