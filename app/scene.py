"""The live 3D view (viser): the map's walls and obstacles, the robot's pose, the trail of
the current episode, and past episodes' trajectories that can be switched on.

Updated from its own 10 Hz thread that reads the latest pose, so the control loop never
waits on viser's sockets.
"""

from __future__ import annotations

import logging
import math
import threading
import time

import numpy as np
import viser

from app.control_loop import ControlLoop
from sim.mapfile import Box, Cylinder
from sim.world import ROBOT_RADIUS, World
from storage.datadir import DataDir
from storage.reader import EpisodeFileError

log = logging.getLogger(__name__)
UPDATE_HZ = 10
PAST_SHOWN = 12  # the most recent episodes listed for switching on
WALL_THICKNESS = 0.08


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))  # wxyz about +z


class LiveScene:
    def __init__(self, world: World, loop: ControlLoop, data: DataDir, host: str = "127.0.0.1",
                 port: int = 8080):
        self.world, self.loop, self.data = world, loop, data
        self.host, self.port = host, port
        self.server: viser.ViserServer | None = None
        self._running = False
        self._thread: threading.Thread | None = None
        self._trail: list[tuple[float, float]] = []
        self._trail_episode: str | None = None
        self._past: dict[str, object] = {}

    @property
    def url(self) -> str:
        port = self.server.get_port() if self.server else self.port
        return f"http://{self.host}:{port}"

    def start(self) -> None:
        self.server = viser.ViserServer(host=self.host, port=self.port, verbose=False)
        self._build_map()
        self.robot = self.server.scene.add_cylinder("/robot", radius=ROBOT_RADIUS, height=0.09,
                                                    color=(230, 230, 235), position=(0, 0, 0.05))
        self.heading = self.server.scene.add_box("/robot/heading", color=(220, 60, 50),
                                                 dimensions=(0.16, 0.04, 0.04),
                                                 position=(0.12, 0.0, 0.06))
        self.trail = self.server.scene.add_line_segments(
            "/trail", np.zeros((1, 2, 3)), (255, 80, 60), thickness=0.04)
        self._past_folder = self.server.gui.add_folder("Past episodes")
        for ep in self.data.catalog.episodes()[-PAST_SHOWN:]:
            self.add_past_episode(ep.id)
        self._running = True
        self._thread = threading.Thread(target=self._run, name="viser-scene", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running = False
        if self._thread:
            self._thread.join(timeout=2)
        if self.server:
            self.server.stop()

    def _build_map(self) -> None:
        spec, scene = self.world.spec, self.server.scene
        h = spec.wall_height
        for i, w in enumerate(spec.walls):
            (ax, ay), (bx, by) = w.start, w.end
            length = math.hypot(bx - ax, by - ay)
            scene.add_box(f"/map/walls/{i}", color=tuple(spec.materials[w.material].color),
                          dimensions=(length, WALL_THICKNESS, h),
                          position=((ax + bx) / 2, (ay + by) / 2, h / 2),
                          wxyz=yaw_quat(math.atan2(by - ay, bx - ax)))
        for i, ob in enumerate(spec.obstacles):
            color = tuple(spec.materials[ob.material].color)
            if isinstance(ob, Box):
                scene.add_box(f"/map/obstacles/{i}", color=color,
                              dimensions=(ob.size[0], ob.size[1], ob.height),
                              position=(*ob.center, ob.height / 2), wxyz=yaw_quat(ob.yaw))
            elif isinstance(ob, Cylinder):
                # viser's cylinder stands along its local z
                scene.add_cylinder(f"/map/obstacles/{i}", radius=ob.radius, height=ob.height,
                                   color=color, position=(*ob.center, ob.height / 2))
        for i, r in enumerate(spec.regions):
            xs, ys = [p[0] for p in r.polygon], [p[1] for p in r.polygon]
            scene.add_box(f"/map/floors/{i}", color=tuple(spec.materials[r.floor].color),
                          dimensions=(max(xs) - min(xs), max(ys) - min(ys), 0.01),
                          position=((max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2, -0.005))

    def add_past_episode(self, episode_id: str) -> None:
        """A checkbox that shows the episode's trajectory (read when first switched on)."""
        if self.server is None or episode_id in self._past:
            return
        with self._past_folder:
            box = self.server.gui.add_checkbox(episode_id, initial_value=False)
        self._past[episode_id] = None

        @box.on_update
        def _(_event) -> None:
            handle = self._past.get(episode_id)
            if handle is None and box.value:
                handle = self._past[episode_id] = self._draw_past(episode_id)
            if handle is not None:
                handle.visible = box.value

    def _draw_past(self, episode_id: str):
        try:
            with self.data.open_episode(episode_id) as view:
                pts = np.array([f.pose[:2] for f in view.reader.frames()])
        except (EpisodeFileError, KeyError) as e:
            log.warning("cannot show %s: %s", episode_id, e)
            return None
        return self.server.scene.add_line_segments(
            f"/past/{episode_id}", _segments(pts, 0.03), (60, 140, 255), thickness=0.03)

    def _run(self) -> None:
        while self._running:
            x, y, yaw = self.loop.robot.pose()
            self.robot.position = (x, y, 0.05)
            self.robot.wxyz = yaw_quat(yaw)
            rec = self.loop.recording()
            if rec is None:
                self._trail, self._trail_episode = [], None
            else:
                if rec.episode_id != self._trail_episode:
                    self._trail, self._trail_episode = [], rec.episode_id
                if not self._trail or math.dist(self._trail[-1], (x, y)) > 0.05:
                    self._trail.append((x, y))
            if len(self._trail) > 1:
                self.trail.points = _segments(np.array(self._trail), 0.02)
                self.trail.visible = True
            else:
                self.trail.visible = False
            time.sleep(1 / UPDATE_HZ)


def _segments(pts: np.ndarray, z: float) -> np.ndarray:
    """(N, 2) points as (N - 1, 2, 3) line segments at height z."""
    p3 = np.concatenate([pts, np.full((len(pts), 1), z)], axis=1)
    return np.stack([p3[:-1], p3[1:]], axis=1).astype(np.float32)
