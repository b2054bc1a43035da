"""The live 3D view: viser serves the map, follows the robot, draws trails."""

import time

import httpx
import numpy as np

from app.runtime import ServeConfig, build
from tests.app.conftest import TOKEN, free_port
from tests.storage.helpers import record


def test_scene_follows_the_robot_and_lists_past_episodes(tmp_path):
    config = ServeConfig(port=free_port(), data=tmp_path / "data", viser=True,
                         viser_port=free_port())
    _, state, _ = build(config, TOKEN)
    past = record(state.data, n=20)
    state.loop.start()
    state.scene.start()
    try:
        assert httpx.get(state.scene.url, timeout=10).status_code == 200  # the viser client
        state.loop.reset_robot("to_classroom", seed=3)
        state.loop.start_recording()
        state.loop.set_mode("expert")
        time.sleep(1.5)
        x, y, _ = state.robot.pose()
        assert np.allclose(state.scene.robot.position[:2], (x, y), atol=0.15)
        assert state.scene.trail.visible and len(state.scene.trail.points) > 3
        assert past.id in state.scene._past
        line = state.scene._draw_past(past.id)
        assert line is not None and len(line.points) == 19
    finally:
        state.loop.stop()
        state.scene.stop()
