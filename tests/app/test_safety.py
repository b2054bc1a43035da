"""A stop is a stop: nobody driving, the deadman, the emergency stop and the throttle limit
hold whatever DART noise or mode is switched on; what the wheels get is what is recorded."""

import json
import time

import pytest
from websockets.sync.client import connect

from storage.datadir import DataDir
from tests.app.conftest import TOKEN

NOISY = {"enabled": True, "sigma": [[0.25, 0.0], [0.0, 0.25]], "seed": 1}


def drive(live, seconds, throttle=0.8):
    with connect(f"{live.ws_url}/ws/teleop?token={TOKEN}", open_timeout=5) as sock:
        t = time.monotonic()
        while time.monotonic() - t < seconds:
            sock.send(json.dumps({"steering": 0.0, "throttle": throttle}))
            time.sleep(1 / 30)


def still(live, seconds=1.0, samples=10):
    """Poses and commands sampled over `seconds`: (moved, any non-zero command)."""
    poses, commands = [], []
    for _ in range(samples):
        s = live.status()
        poses.append(s["robot"]["pose"])
        commands.append(s["command"])
        time.sleep(seconds / samples)
    moved = max(abs(p[0] - poses[0][0]) + abs(p[1] - poses[0][1]) + abs(p[2] - poses[0][2])
                for p in poses)
    return moved, any(c["steering"] or c["throttle"] for c in commands)


@pytest.fixture(autouse=True)
def clean(live):
    with live.client() as c:
        c.put("/api/estop", json={"engaged": False})
        c.post("/api/mode", json={"mode": "manual"})
        c.post("/api/robot/reset", json={"task": "traverse_hallway"})
        c.put("/api/teleop", json={"max_throttle": 1.0})
    yield
    with live.client() as c:
        c.put("/api/dart", json={"enabled": False, "sigma": [[0, 0], [0, 0]], "iteration": 0})
        c.put("/api/estop", json={"engaged": False})
        c.post("/api/mode", json={"mode": "manual"})
        if live.status()["recording"]:
            c.post("/api/recording/stop")


def test_dart_noise_never_drives_a_robot_nobody_drives(live):
    with live.client() as c:
        assert c.put("/api/dart", json=NOISY).status_code == 200
    time.sleep(0.2)
    moved, commanded = still(live, 1.5, 15)
    assert moved < 1e-6 and not commanded
    drive(live, 0.5)  # a driver, then the deadman: noise stops with the driver
    time.sleep(0.4)
    moved, commanded = still(live, 1.0)
    assert moved < 1e-6 and not commanded


def test_the_throttle_limit_bounds_what_is_executed_noise_included(live):
    with live.client() as c:
        c.put("/api/teleop", json={"max_throttle": 0.2})
        c.put("/api/dart", json={"enabled": True, "sigma": [[0.5, 0.0], [0.0, 1.0]], "seed": 2})
        eid = c.post("/api/recording/start").json()["episode_id"]
        drive(live, 1.5, throttle=0.2)
        c.post("/api/recording/stop")
    with DataDir(live.state.data.root).open_episode(eid) as view:
        frames = list(view.frames())
    executed = [f.executed for f in frames]
    assert len(executed) > 20 and max(abs(e.throttle) for e in executed) <= 0.2 + 1e-9
    assert len({e.throttle for e in executed}) > 3  # noise is there, inside the limit
    # the wheels got exactly the commands the file says were executed
    sent = {(round(a.steering, 9), round(a.throttle, 9)) for a, _ in live.state.robot.actuations}
    assert {(round(e.steering, 9), round(e.throttle, 9)) for e in executed} <= sent | {(0.0, 0.0)}


def test_the_emergency_stop_holds_in_every_mode_until_released(live):
    with live.client() as c:
        c.put("/api/dart", json=NOISY)
        assert c.put("/api/estop", json={"engaged": True}).json() == {"engaged": True}
        assert live.status()["estop"] is True
        drive(live, 0.6)  # a driver pushing hard
        moved, commanded = still(live, 0.5, 5)
        assert moved < 1e-6 and not commanded
        assert c.post("/api/mode", json={"mode": "expert"}).status_code == 200
        moved, commanded = still(live, 1.0)
        assert moved < 1e-6 and not commanded  # the expert is held too
        assert c.put("/api/estop", json={"engaged": False}).json() == {"engaged": False}
        time.sleep(0.5)
        moved, _ = still(live, 1.0)
        assert moved > 0.01  # released: the expert drives again
        assert c.put("/api/estop", json={"engaged": "later"}).status_code == 422
