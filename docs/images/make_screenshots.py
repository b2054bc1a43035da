"""Screenshots of each view at 1400x900 for the README: a server on the simulated robot with
a fresh data folder, two expert episodes recorded through the control loop, and Debian's
Chromium. Run from the repository root:

    .venv/bin/python docs/images/make_screenshots.py
"""

from __future__ import annotations

import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

import uvicorn
from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from app.assembly import ServeConfig, build  # noqa: E402

OUT = Path(__file__).resolve().parent
SIZE = {"width": 1400, "height": 900}


def serve(data: Path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    app, state, token = build(ServeConfig(port=port, data=data, viser=True), "screenshots")
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    threading.Thread(target=server.run, daemon=True).start()
    while not server.started:
        time.sleep(0.05)
    return f"http://127.0.0.1:{port}", state, token, server


def record_expert(state, task: str, seconds: float) -> None:
    loop = state.loop
    loop.set_task(task)
    loop.reset_robot(task, seed=1)
    loop.set_mode("expert")
    loop.start_recording()
    time.sleep(seconds)
    if loop.recording() is not None:
        loop.stop_recording()
    loop.set_mode("manual")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        url, state, token, server = serve(Path(tmp) / "data")
        try:
            record_expert(state, "traverse_hallway", 4.0)
            record_expert(state, "to_hallway", 5.0)
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path="/usr/bin/chromium",
                                            args=["--no-sandbox", "--disable-gpu"])
                page = browser.new_context(viewport=SIZE).new_page()
                page.goto(f"{url}/?token={token}#drive")
                page.wait_for_function("document.getElementById('conn').textContent === 'online'")
                state.loop.set_task("to_classroom")
                state.loop.reset_robot("to_classroom", seed=2)
                state.loop.set_mode("expert")
                page.wait_for_timeout(4000)  # the 3D view loads, the robot drives
                page.screenshot(path=str(OUT / "drive.png"))
                state.loop.set_mode("manual")
                page.locator("#tabs button[data-view='episodes']").click()
                page.wait_for_function("document.querySelectorAll('#episodes-table img.thumb').length >= 2")
                page.wait_for_timeout(800)
                page.screenshot(path=str(OUT / "episodes.png"))
                page.locator("#episodes-table tbody tr").first.click()
                page.wait_for_function("review.chart !== null")
                page.locator("#ep-scrub").fill("40")
                page.wait_for_timeout(800)
                page.screenshot(path=str(OUT / "review.png"))
                page.locator("#tabs button[data-view='train']").click()
                page.wait_for_selector("#t-split")
                page.wait_for_timeout(800)
                page.screenshot(path=str(OUT / "train.png"))
                browser.close()
        finally:
            server.should_exit = True
    for name in ("drive", "episodes", "review", "train"):
        print(f"wrote {OUT / (name + '.png')}")


if __name__ == "__main__":
    main()
