"""A real server on loopback for the API and browser tests."""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass

import httpx
import pytest
import uvicorn

from app.runtime import ServeConfig, build

TOKEN = "test-token-123"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class LiveServer:
    url: str
    ws_url: str
    state: object
    token: str = TOKEN

    def client(self, token: str | None = TOKEN) -> httpx.Client:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=10)

    def status(self) -> dict:
        with self.client() as c:
            return c.get("/api/status").json()


def start_server(tmp_path, **overrides):
    port = free_port()
    config = ServeConfig(port=port, data=tmp_path / "data", viser=False, **overrides)
    app, state, _ = build(config, TOKEN)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning",
                                           ws_ping_interval=None))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.started, "server did not start"
    live = LiveServer(f"http://127.0.0.1:{port}", f"ws://127.0.0.1:{port}", state)
    return live, server, thread


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    live, server, thread = start_server(tmp_path_factory.mktemp("server"))
    yield live
    server.should_exit = True
    thread.join(timeout=10)
