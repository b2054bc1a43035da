"""A recording that fills the disk, run as a user would meet it: the data folder on a real
tmpfs of a few hundred kilobytes, in a private mount namespace (`unshare -rm`, so no root
is needed and nothing outside sees the mount).

    unshare -rm python -m tests.app.disk_full_scenario MOUNTPOINT OUT [SIZE]

Starts a server on the full folder's floor, records in expert mode until the disk is
full, checks what the page would see, restarts the server on the full disk, copies the
folder to OUT (the tmpfs goes with the namespace); then makes the episodes folder
read-only and tries to record again; prints one JSON report.
"""

from __future__ import annotations

import json
import logging
import shutil
import subprocess
import sys
import time
from pathlib import Path

from tests.app.conftest import start_server


def wait_for(fn, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = fn()
        if value:
            return value
        time.sleep(0.05)
    return None


def main(mount: Path, out: Path, size: str = "900k") -> dict:
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mount)], check=True)
    report: dict = {}
    live, server, thread = start_server(mount)
    with live.client() as c:
        c.post("/api/mode", json={"mode": "expert"})
        started = c.post("/api/recording/start").json()
        report["episode_id"] = started["episode_id"]
        t0 = time.monotonic()
        status = wait_for(lambda: (s := live.status())["recording"] is None and s, 60)
        report["stopped_after_s"] = round(time.monotonic() - t0, 2)
        report["recording_error"] = status and status["recording_error"]
        report["storage_low"] = status and status["storage"]["low"]
        report["loop_p99_ms"] = status and status["loop"]["period_p99_ms"]
        report["stop_answer"] = c.post("/api/recording/stop").status_code
        r = c.post("/api/recording/start")
        report["restart_recording"] = [r.status_code, r.json()["detail"]]
        report["serving"] = c.get("/api/episodes").status_code
        c.post("/api/mode", json={"mode": "manual"})
    time.sleep(1.0)  # the background salvage tries (and fails: the disk is still full)
    server.should_exit = True
    thread.join(timeout=20)
    report["part_files"] = sorted(p.name for p in (mount / "data" / "episodes").iterdir())
    live, server, thread = start_server(mount)  # the next start, on the full disk
    report["second_start_status"] = live.status()["storage"]["low"]
    server.should_exit = True
    thread.join(timeout=20)
    shutil.copytree(mount / "data", out / "data")
    report["read_only"] = read_only_folder(mount)
    return report


def read_only_folder(mount: Path) -> dict:
    """The episodes folder made read-only (a bind mount over it): recording is refused with
    a message, and the server goes on."""
    mount = mount.with_name(mount.name + "-ro")  # beside the full one, which stays busy
    mount.mkdir(exist_ok=True)
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=50m", "tmpfs", str(mount)], check=True)
    live, server, thread = start_server(mount)
    episodes = mount / "data" / "episodes"
    subprocess.run(["mount", "--bind", str(episodes), str(episodes)], check=True)
    subprocess.run(["mount", "-o", "remount,ro,bind", str(episodes)], check=True)
    with live.client() as c:
        r = c.post("/api/recording/start")
        out = {"start": [r.status_code, r.json()["detail"]], "serving": c.get("/api/status").status_code}
    server.should_exit = True
    thread.join(timeout=20)
    return out


if __name__ == "__main__":
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    args = sys.argv[1:]
    print(json.dumps(main(Path(args[0]), Path(args[1]), *args[2:])))
