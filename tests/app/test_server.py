"""The HTTP and WebSocket API through a real uvicorn server on loopback."""

import json
import struct
import subprocess
import sys
import time

import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from tests.app.conftest import TOKEN


def ws(live, path, token=TOKEN, **kw):
    q = f"?token={token}" if token else ""
    return connect(f"{live.ws_url}{path}{q}", open_timeout=5, **kw)


def moved(a, b, eps=1e-3):
    return abs(a[0] - b[0]) + abs(a[1] - b[1]) > eps


@pytest.fixture(autouse=True)
def fresh_state(live):
    with live.client() as c:
        c.post("/api/mode", json={"mode": "manual"})
        if live.status()["recording"]:
            c.post("/api/recording/stop")
        c.post("/api/robot/reset", json={"task": "traverse_hallway"})
        c.put("/api/teleop", json={"max_throttle": 1.0})
    time.sleep(0.2)


def test_health_is_open_and_everything_else_needs_the_token(live):
    with live.client(token=None) as c:
        assert c.get("/api/health").json() == {"ok": True}
        r = c.get("/api/status")
        assert r.status_code == 401 and "token" in r.json()["detail"]
        assert c.get("/api/episodes").status_code == 401
        assert c.post("/api/task", json={"task": "to_hallway"}).status_code == 401
        assert c.get("/").status_code == 401 and c.get(f"/?token={TOKEN}").status_code == 200
        # the query token opens pages only: a leaked URL cannot drive a POST or read the API
        assert c.get(f"/api/status?token={TOKEN}").status_code == 401
        assert c.post(f"/api/task?token={TOKEN}", json={"task": "to_hallway"}).status_code == 401
        assert c.post(f"/api/recording/start?token={TOKEN}").status_code == 401
        assert c.get("/openapi.json").status_code == 401 and c.get("/docs").status_code == 401
        assert c.get(f"/openapi.json?token={TOKEN}").json()["info"]["title"] == "SMIL Studio"
        assert c.get(f"/docs?token={TOKEN}").status_code == 200
        assert c.get("/redoc").status_code == 404
    with live.client(token="wrong") as c:
        assert c.get("/api/status").status_code == 401
    with live.client(token=None) as c:  # a header that is not ASCII: refused, not a 500
        r = c.get("/api/status", headers={"Authorization": "Bearer tökén".encode()})
        assert r.status_code == 401
        assert c.get("/api/health").json() == {"ok": True}  # the connection is still good


def test_status_has_the_contract_fields(live):
    s = live.status()
    assert set(s) >= {"robot", "mode", "task", "recording", "loop", "driver"}
    assert set(s["robot"]) >= {"kind", "map", "pose", "environment"}
    assert s["robot"]["kind"] == "sim" and s["robot"]["map"] == "floor3"
    assert s["robot"]["environment"] == "hallway" and len(s["robot"]["pose"]) == 3
    assert s["loop"]["hz"] > 10 and s["loop"]["period_p99_ms"] > 0
    assert set(s["loop"]["sections"]) >= {"camera", "decide", "act", "record"}


def test_meta_lists_what_the_page_builds_its_selectors_from(live):
    from sim.tasks import TASKS
    from trainer.config import PRESETS, VARIANTS

    with live.client() as c:
        meta = c.get("/api/meta").json()
        assert c.get("/api/meta", headers={"Authorization": ""}).status_code == 401
    assert meta["tasks"] == list(TASKS) and meta["variants"] == list(VARIANTS)
    assert sorted(meta["presets"]) == sorted(PRESETS) and meta["presets"][0] == "cpu-quick"
    assert meta["backbones"] == ["compact", "lite", "resnet18"]
    # the training form fills in a Table II recipe's training (smil experiment table2 --recipe)
    assert meta["train_recipes"]["one-network"] == {"epochs": 4, "members": 1, "steer_weight": 4.0,
                                                    "flip_tasks": list(TASKS), "ema": 0.998}
    assert meta["train_recipes"]["published"]["members"] == 3
    assert "ema" not in meta["train_recipes"]["published"]
    assert meta["modes"] == ["manual", "expert", "autonomous"]
    assert {"sim", "create2"} <= set(meta["robots"]) and meta["robot"] == "sim"
    assert {"floor1", "floor3"} <= set(meta["floors"]) and "train" in meta["job_kinds"]


def test_task_and_mode(live):
    with live.client() as c:
        assert c.post("/api/task", json={"task": "to_hallway"}).json()["index"] == 3
        assert live.status()["task"] == "to_hallway"
        r = c.post("/api/task", json={"task": "fly"})
        assert r.status_code == 422 and "unknown task 'fly'" in r.json()["detail"]
        assert c.post("/api/mode", json={"mode": "expert"}).status_code == 200
        assert live.status()["mode"] == "expert"
        r = c.post("/api/mode", json={"mode": "autonomous"})
        assert r.status_code == 409 and "no policy" in r.json()["detail"]
        assert c.post("/api/mode", json={"mode": "sideways"}).status_code == 422


def test_expert_mode_drives_the_robot(live):
    with live.client() as c:
        c.post("/api/task", json={"task": "traverse_hallway"})
        before = live.status()["robot"]["pose"]
        c.post("/api/mode", json={"mode": "expert"})
        time.sleep(1.5)
        assert moved(before, live.status()["robot"]["pose"], 0.2)


def test_recording_makes_an_episode_of_the_right_task(live):
    with live.client() as c:
        eid = c.post("/api/recording/start", json={"task": "traverse_classroom"}).json()["episode_id"]
        assert live.status()["recording"]["episode_id"] == eid
        assert c.post("/api/recording/start").status_code == 409  # one at a time
        time.sleep(1.0)
        stop = c.post("/api/recording/stop").json()
        assert stop["episode_id"] == eid and stop["frames"] >= 10
        ep = c.get(f"/api/episodes/{eid}").json()
        assert ep["task"] == "traverse_classroom" and ep["task_index"] == 1
        assert ep["mode"] == "manual" and ep["robot"] == "sim" and ep["dropped"] == 0
        jpg = c.get(f"/api/episodes/{eid}/frames/3.jpg")
        assert jpg.headers["content-type"] == "image/jpeg" and jpg.content[:2] == b"\xff\xd8"
        assert c.get(f"/api/episodes/{eid}/frames/99999.jpg").status_code == 404
        assert c.get(f"/api/episodes/{eid}/file").content[:8] == b"\x89MCAP0\r\n"
        assert c.post("/api/recording/stop").status_code == 409


def test_switching_task_while_recording_starts_the_next_episode(live):
    with live.client() as c:
        first = c.post("/api/recording/start", json={"task": "traverse_hallway"}).json()["episode_id"]
        time.sleep(0.5)
        r = c.post("/api/task", json={"task": "to_classroom"}).json()
        assert r["finished_episode"] == first and r["episode_id"] != first
        time.sleep(0.5)
        second = c.post("/api/recording/stop").json()["episode_id"]
        a, b = c.get(f"/api/episodes/{first}").json(), c.get(f"/api/episodes/{second}").json()
        assert (a["task"], a["outcome"]) == ("traverse_hallway", "task_switched")
        assert b["task"] == "to_classroom" and b["frames"] > 0


def test_camera_delivers_frames_with_increasing_sequence(live):
    with ws(live, "/ws/camera") as sock:
        msgs = [sock.recv(timeout=5) for _ in range(6)]
    seqs = []
    for m in msgs:
        seq, capture_ns, send_ns = struct.unpack("<QQQ", m[:24])
        assert m[24:26] == b"\xff\xd8" and send_ns >= capture_ns > 0
        seqs.append(seq)
    assert seqs == sorted(seqs) and len(set(seqs)) == 6


def test_teleop_moves_and_the_deadman_stops(live):
    before = live.status()["robot"]["pose"]
    with ws(live, "/ws/teleop") as sock:
        for _ in range(15):  # 0.5 s at 30 Hz
            sock.send(json.dumps({"steering": 0.0, "throttle": 0.8}))
            time.sleep(1 / 30)
        moving = live.status()["robot"]["pose"]
        assert moved(before, moving, 0.05)
        time.sleep(0.5)  # no command for longer than the 300 ms deadman
        a = live.status()["robot"]["pose"]
        time.sleep(0.4)
        b = live.status()["robot"]["pose"]
        assert not moved(a, b)


def test_closing_the_socket_stops_the_robot(live):
    sock = ws(live, "/ws/teleop")
    for _ in range(6):
        sock.send(json.dumps({"steering": 0.0, "throttle": 0.8}))
        time.sleep(1 / 30)
    sock.close()
    time.sleep(0.15)
    a = live.status()["robot"]["pose"]
    time.sleep(0.3)
    assert not moved(a, live.status()["robot"]["pose"])


def test_bad_teleop_messages_are_refused_and_the_robot_stays(live):
    before = live.status()
    bad = ["not json", json.dumps([1, 2]), json.dumps({"steering": 2.0, "throttle": 0.5}),
           '{"steering": NaN, "throttle": 0.5}', '{"steering": 0, "throttle": Infinity}',
           json.dumps({"steering": 0, "throttle": "fast"}), json.dumps({"throttle": 0.5}),
           json.dumps({"steering": 0, "throttle": 0.5, "boost": True})]
    with ws(live, "/ws/teleop") as sock:
        errors = []
        for m in bad:
            sock.send(m)
            while True:
                reply = json.loads(sock.recv(timeout=5))
                if reply["type"] == "error":
                    errors.append(reply["detail"])
                    break
        time.sleep(0.3)
        after = live.status()
    assert len(errors) == len(bad)
    assert any("[-1, 1]" in e for e in errors) and any("finite" in e for e in errors)
    assert after["teleop"]["refused"] - before["teleop"]["refused"] == len(bad)
    assert not moved(before["robot"]["pose"], after["robot"]["pose"])


def test_one_driver_at_a_time_and_explicit_take_over(live):
    with ws(live, "/ws/teleop") as first, ws(live, "/ws/teleop") as second:
        first.send(json.dumps({"steering": 0.0, "throttle": 0.0}))
        start = live.status()["robot"]["pose"]
        second.send(json.dumps({"steering": 0.0, "throttle": 1.0}))
        while (reply := json.loads(second.recv(timeout=5)))["type"] != "error":
            pass
        assert "another client is driving" in reply["detail"]
        time.sleep(0.3)
        assert not moved(start, live.status()["robot"]["pose"])
        second.send(json.dumps({"take_over": True}))
        for _ in range(12):
            second.send(json.dumps({"steering": 0.0, "throttle": 1.0}))
            time.sleep(1 / 30)
        assert moved(start, live.status()["robot"]["pose"], 0.05)


def _client_id(sock) -> str:
    while (msg := json.loads(sock.recv(timeout=5)))["type"] != "status":
        pass
    return msg["client_id"]


def test_only_the_page_that_drives_changes_the_robot(live):
    with ws(live, "/ws/teleop") as first, ws(live, "/ws/teleop") as second:
        a, b = _client_id(first), _client_id(second)
        with live.client() as c:
            as_ = lambda who: {"X-Smil-Client": who}  # noqa: E731
            for method, path, body in [("POST", "/api/mode", {"mode": "expert"}),
                                       ("POST", "/api/task", {"task": "to_hallway"}),
                                       ("POST", "/api/recording/start", {}),
                                       ("POST", "/api/robot/reset", {}),
                                       ("PUT", "/api/dart", {"enabled": True}),
                                       ("POST", "/api/deploy/rollback", {}),
                                       ("POST", "/api/jobs", {"kind": "train", "deploy": True})]:
                r = c.request(method, path, json=body, headers=as_(b))
                assert r.status_code == 409 and "press Take over" in r.json()["detail"], path
            after = live.status()
            assert (after["mode"], after["task"], after["recording"]) == ("manual", "traverse_hallway", None)
            assert c.put("/api/estop", json={"engaged": True}, headers=as_(b)).json()["engaged"]
            assert c.put("/api/estop", json={"engaged": False}, headers=as_(b)).status_code == 200
            assert c.post("/api/mode", json={"mode": "expert"}, headers=as_(a)).status_code == 200
            second.send(json.dumps({"take_over": True}))
            time.sleep(0.2)
            assert c.post("/api/mode", json={"mode": "manual"}, headers=as_(a)).status_code == 409
            assert c.post("/api/mode", json={"mode": "manual"}, headers=as_(b)).status_code == 200
            # a request that names no page (a script with the token) acts as an operator
            assert c.post("/api/task", json={"task": "traverse_hallway"}).status_code == 200


def test_server_enforces_the_throttle_limit(live):
    with live.client() as c:
        c.put("/api/teleop", json={"max_throttle": 0.3})
        assert c.put("/api/teleop", json={"max_throttle": 3}).status_code == 422
    a = live.status()["robot"]["pose"]
    with ws(live, "/ws/teleop") as sock:
        t = time.monotonic()
        while time.monotonic() - t < 1.0:
            sock.send(json.dumps({"steering": 0.0, "throttle": 1.0}))
            time.sleep(1 / 30)
    b = live.status()["robot"]["pose"]
    assert 0.03 < abs(b[0] - a[0]) <= 0.3 * 0.5 * 1.1 + 0.02  # at most 0.15 m/s


def test_websockets_need_the_token_and_a_good_origin(live):
    for path in ("/ws/camera", "/ws/teleop"):
        for kw in ({"token": None}, {"token": "wrong"}, {"origin": "http://evil.example"}):
            with pytest.raises(InvalidStatus, match="403"):
                ws(live, path, **kw)
    with ws(live, "/ws/camera", origin=live.url) as sock:
        assert len(sock.recv(timeout=5)) > 24


def test_binding_beyond_loopback_without_a_token_is_refused(tmp_path):
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    p = subprocess.run([sys.executable, "-m", "app.cli", "serve", "--host", "0.0.0.0", "--data",
                        str(tmp_path / "d"), "--no-viser"], capture_output=True, text=True,
                       timeout=60, env=env)
    assert p.returncode == 2
    assert "SMIL_TOKEN" in p.stderr and "Traceback" not in p.stderr


def test_with_random_appearance_every_recording_sees_the_floor_anew(tmp_path):
    import numpy as np
    import simplejpeg

    from app.robots import SimConfig
    from storage.datadir import DataDir
    from tests.app.conftest import start_server

    live, server, thread = start_server(tmp_path, robot=SimConfig(appearance="random"))
    try:
        firsts = []
        with live.client() as c:
            for _ in range(2):
                c.post("/api/robot/reset", json={"task": "traverse_hallway"})
                eid = c.post("/api/recording/start").json()["episode_id"]
                deadline = time.monotonic() + 20  # a few frames, however busy the machine
                while (live.state.loop.recording().frames < 3 and time.monotonic() < deadline):
                    time.sleep(0.05)
                c.post("/api/recording/stop")
                with DataDir(live.state.data.root).open_episode(eid) as view:
                    assert view.reader.meta.extra["appearance"] == "random"
                    firsts.append(simplejpeg.decode_jpeg(view.frame(0).jpeg).astype(int))
        assert np.abs(firsts[0] - firsts[1]).mean() > 3  # the same start, another look
    finally:
        server.should_exit = True
        thread.join(timeout=20)
