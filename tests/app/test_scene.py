"""The live 3D view: viser serves the map, follows the robot, draws trails; the browser
reaches it only through the app, behind the token and the Origin check."""

import time

import httpx
import numpy as np
import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from app.assembly import ServeConfig, build
from tests.app.conftest import TOKEN, free_port, start_server
from tests.storage.helpers import record


def test_scene_follows_the_robot_and_lists_past_episodes(tmp_path):
    config = ServeConfig(port=free_port(), data=tmp_path / "data", viser=True)
    _, state, _ = build(config, TOKEN)
    past = record(state.data, n=20)
    state.loop.start()
    state.scene.start()
    try:
        assert state.scene.server.get_port() > 0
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


@pytest.fixture(scope="module")
def viser_live(tmp_path_factory):
    live, server, thread = start_server(tmp_path_factory.mktemp("viser"), viser=True)
    yield live
    server.should_exit = True
    thread.join(timeout=20)


def test_the_3d_view_is_served_through_the_app_behind_the_token(viser_live):
    live = viser_live
    assert live.status()["viser_url"] == "/viser/"
    assert httpx.get(f"{live.url}/viser/").status_code == 401
    page = httpx.get(f"{live.url}/viser/?token={TOKEN}")
    assert page.status_code == 200 and "<html" in page.text[:200].lower()
    protocol = f"viser-v{viser.__version__}"
    with connect(f"{live.ws_url}/viser/ws?token={TOKEN}", subprotocols=[protocol],
                 open_timeout=5, max_size=None) as sock:
        assert sock.subprotocol == protocol
        first = sock.recv(timeout=10)  # the scene, relayed from viser's loopback server
        assert isinstance(first, bytes) and len(first) > 0
    for url, headers in ((f"{live.ws_url}/viser/ws", {}),
                         (f"{live.ws_url}/viser/ws?token={TOKEN}", {"Origin": "http://evil.example"})):
        with pytest.raises(InvalidStatus):
            connect(url, subprotocols=[protocol], additional_headers=headers, open_timeout=5)


def listening_addresses(port: int) -> set[str]:
    """The local addresses this machine listens on at `port` (from /proc/net/tcp*)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                address, hex_port = local.split(":")
                if state == "0A" and int(hex_port, 16) == port:
                    found.add(address)
    return found


def test_viser_itself_listens_on_loopback_only(viser_live):
    addresses = listening_addresses(viser_live.state.scene.server.get_port())
    assert addresses == {"0100007F"}  # 127.0.0.1, and nothing else (no 0.0.0.0, no ::)
