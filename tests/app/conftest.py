"""A real server on loopback for the API and browser tests."""

from __future__ import annotations

import os
import shutil
import threading
import time
from dataclasses import dataclass

import httpx
import pytest
import uvicorn

from app.assembly import ServeConfig, build
from tests.ports import free_port

TOKEN = "test-token-123"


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
    config = ServeConfig(**({"port": port, "data": tmp_path / "data", "viser": False} | overrides))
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


def server_with_episodes(tmp_path_factory, name: str, tasks, per_task: int, frames: int):
    """A module's own server whose data folder holds synthetic episodes (a generator for
    a fixture: yields the LiveServer with `.episodes`, stops the server after)."""
    from tests.storage.helpers import record

    live, server, thread = start_server(tmp_path_factory.mktemp(name))
    live.episodes = [record(live.state.data, n=frames, task=t) for t in tasks for _ in range(per_task)]
    yield live
    server.should_exit = True
    thread.join(timeout=20)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    live, server, thread = start_server(tmp_path_factory.mktemp("server"))
    yield live
    server.should_exit = True
    thread.join(timeout=10)


CHROMIUM = os.environ.get("SMIL_TEST_CHROMIUM", "/usr/bin/chromium")  # Debian's; a test moves it
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]


@pytest.fixture(scope="session")
def browser():
    """Debian's Chromium through Playwright (never `playwright install`)."""
    if not shutil.which(CHROMIUM):  # a failure, not a skip: a green run means these ran
        pytest.fail(f"the browser tests drive Debian's Chromium at {CHROMIUM}, which is not "
                    "installed: run `sudo apt-get install chromium` (or `.ci/run`, which "
                    "installs it) and run the tests again", pytrace=False)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


def open_page(browser, live, view: str = ""):
    """A fresh page on the server; fails the test if the page threw a JavaScript error."""
    context = browser.new_context(viewport={"width": 1280, "height": 900}, accept_downloads=True)
    pg = context.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(f"{live.url}/?token={TOKEN}{'#' + view if view else ''}")
    yield pg
    context.close()
    assert errors == [], f"JavaScript errors on the page: {errors}"


def hold_the_first_answer(page, url_pattern: str) -> list:
    """Holds back the answer to the first request matching the pattern (the list gets its
    route; `route.continue_()` lets it through) and lets every later one through, so that
    the first answer arrives after a newer one, as it can on a busy server."""
    held: list = []

    def route(r):
        if held:
            r.continue_()
        else:
            held.append(r)

    page.route(url_pattern, route)
    return held
