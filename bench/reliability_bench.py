"""Faults injected into a real server, and what each one cost (docs/reliability.md).

- SIGKILL of `smil serve` at three moments of a recording: frames accepted before the kill
  against frames recovered when the folder is next opened.
- A stalled network mid-drive (the driver stops sending, the socket stays open) and a
  dropped one (the driver's process is killed): time from its last command to the robot's
  stop.
- 50 viewers, 5 of them stalled (connected, never reading): the control loop's period p99
  against the same loop with no viewer.
- Each kind of catalog damage: what the server says, and what `smil repair` brings back.

The disk-full and fuzz runs have their own entry points (tests/app/disk_full_scenario.py,
SMIL_FUZZ_EXAMPLES and SMIL_FUZZ_REPORT with tests/app/test_fuzz.py); `smil bench --only
reliability` runs this file's cases.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import httpx
import numpy as np

from bench import Benchmark, Result

TOKEN = "bench"
SMIL = [sys.executable, "-m", "app.cli"]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _serve(data: Path):
    port = _port()
    env = os.environ | {"SMIL_TOKEN": TOKEN}
    proc = subprocess.Popen([*SMIL, "serve", "--no-viser", "--port", str(port), "--data", str(data)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=10,
                          headers={"Authorization": f"Bearer {TOKEN}"})
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if client.get("/api/health").status_code == 200:
                return proc, client, port
        except httpx.TransportError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError(f"smil serve did not start: {proc.stderr.read()[-2000:]}")


def kill_during_recording(moment: str, recording_s: float = 3.0) -> dict:
    """SIGKILL at `moment` (start: 0.3 s in; middle: `recording_s` in; stop: while the stop
    request finishes the file); frames accepted vs recovered at the next open."""
    from storage.datadir import DataDir

    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        proc, c, _ = _serve(data)
        c.post("/api/mode", json={"mode": "expert"})
        c.post("/api/recording/start")
        time.sleep(0.3 if moment == "start" else recording_s)
        accepted = c.get("/api/status").json()["recording"]["frames"]
        if moment == "stop":  # killed while the stop request closes and renames the file
            import threading

            threading.Thread(target=lambda: _quietly(c.post, "/api/recording/stop"), daemon=True).start()
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        c.close()
        reopened = DataDir(data)
        eps = reopened.catalog.episodes()
        recovered = sum(e.frames for e in eps)
        return {"moment": moment, "accepted": accepted, "recovered": recovered,
                "lost_frames": max(0, accepted - recovered), "episodes": len(eps),
                "recovered_flag": [e.recovered for e in eps]}


def _quietly(fn, *args):
    try:
        fn(*args)
    except httpx.TransportError:
        pass  # the server died under the request, as intended


DRIVER = textwrap.dedent("""
    import json, sys, time
    from websockets.sync.client import connect
    url, how = sys.argv[1], sys.argv[2]
    ws = connect(url)
    end = time.time() + 1.0
    while time.time() < end:
        ws.send(json.dumps({"steering": 0.0, "throttle": 0.8}))
        last = time.time_ns()
        time.sleep(1 / 30)
    print(last, flush=True)
    time.sleep(30)  # stalled: the socket stays open, nothing more is sent (or killed meanwhile)
""")


def network_drop(how: str) -> dict:
    """`stalled`: the driver stops sending; `dropped`: its process dies. The time from its
    last command to the robot's stop."""
    from bench.app_bench import _start

    with tempfile.TemporaryDirectory() as tmp:
        url, state, server, thread = _start(Path(tmp))
        try:
            p = subprocess.Popen([sys.executable, "-c", DRIVER, f"{url}/ws/teleop?token={TOKEN}", how],
                                 stdout=subprocess.PIPE, text=True)
            last_ns = int(p.stdout.readline())
            if how == "dropped":
                p.kill()
            time.sleep(1.0)
            p.kill()
            p.wait()
            stops = [ns for a, ns in state.robot.actuations if a.throttle == 0.0 and ns > last_ns]
            return {"how": how, "stop_after_ms": round((min(stops) - last_ns) / 1e6, 1) if stops else None}
        finally:
            server.should_exit = True
            thread.join(timeout=10)


VIEWERS = textwrap.dedent("""
    import sys, threading, time
    from websockets.sync.client import connect
    url, n, stalled, seconds = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
    held = [connect(url, max_size=None) for _ in range(stalled)]   # connected, never read
    def view():
        with connect(url, max_size=None) as ws:
            end = time.time() + seconds
            while time.time() < end:
                ws.recv(timeout=5)
    ts = [threading.Thread(target=view) for _ in range(n)]
    for t in ts: t.start()
    for t in ts: t.join()
""")


def viewers_load(viewers: int, stalled: int, seconds: float = 8.0) -> dict:
    """The loop's period p99 with `viewers` reading and `stalled` connected and silent,
    against the same server with nobody watching, in the same run."""
    from bench.app_bench import _start

    with tempfile.TemporaryDirectory() as tmp:
        url, state, server, thread = _start(Path(tmp))
        try:
            time.sleep(1.0)
            state.loop.timer = type(state.loop.timer)()
            time.sleep(seconds)
            alone = float(np.percentile(state.loop.timer.periods_s() * 1e3, 99))
            state.loop.timer = type(state.loop.timer)()
            subprocess.run([sys.executable, "-c", VIEWERS, f"{url}/ws/camera?token={TOKEN}",
                            str(viewers), str(stalled), str(seconds)], check=True, timeout=120)
            loaded = float(np.percentile(state.loop.timer.periods_s() * 1e3, 99))
            return {"viewers": viewers, "stalled": stalled, "period_p99_ms": round(loaded, 2),
                    "alone_p99_ms": round(alone, 2), "hz": state.loop.timer.stats()["hz"]}
        finally:
            server.should_exit = True
            thread.join(timeout=10)


def catalog_damage(how: str) -> dict:
    """Damage the catalog; what a command says, and what `smil repair` restores."""
    from bench.faults import damage_catalog
    from bench.storage_bench import frames, meta, sim_jpegs
    from storage.datadir import DataDir

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "data"
        data = DataDir(root)
        jpegs = sim_jpegs(8)
        for _ in range(3):
            rec = data.start_recording(meta(data))
            for f in frames(jpegs, 20):
                rec.put(f)
            data.finish_recording(rec, "stopped")
        data.catalog.engine.dispose()
        if how == "deleted":
            (root / "smil.db").unlink()
            for extra in root.glob("smil.db-*"):
                extra.unlink()
        else:
            damage_catalog(root / "smil.db", how)
        said = subprocess.run([*SMIL, "episodes", "list", "--data", str(root)], capture_output=True,
                              text=True, timeout=120)
        repaired = subprocess.run([*SMIL, "repair", "--data", str(root), "--json"],
                                  capture_output=True, text=True, timeout=120)
        report = json.loads(repaired.stdout) if repaired.returncode == 0 else {}
        return {"damage": how, "exit": said.returncode, "message": said.stderr.strip()[:300],
                "restored_episodes": report.get("episodes"), "of": 3,
                "moved_aside": bool(report.get("moved_aside"))}


def bench_reliability() -> list[Result]:
    results = []
    for moment in ("start", "middle", "stop"):
        r = kill_during_recording(moment)
        results.append(Result(f"reliability.SIGKILL at {moment}: frames lost", r["lost_frames"],
                              r["accepted"], "frames", "frames accepted before the kill",
                              higher_is_better=False, target="< 10 (0.5 s)", details=r))
    for how in ("stalled", "dropped"):
        r = network_drop(how)
        results.append(Result(f"reliability.network {how}: stop after", r["stop_after_ms"] or -1,
                              300.0, "ms", "the 300 ms deadman", higher_is_better=False,
                              target="<= 350 ms", details=r))
    r = viewers_load(50, 5)
    results.append(Result("reliability.loop p99, 50 viewers + 5 stalled", r["period_p99_ms"],
                          r["alone_p99_ms"], "ms", "the same loop with no viewer",
                          higher_is_better=False, target="within 5 ms", details=r))
    for how in ("deleted", "header", "truncated", "middle"):
        r = catalog_damage(how)
        results.append(Result(f"reliability.catalog {how}: episodes restored",
                              r["restored_episodes"] or 0, r["of"], "episodes", "episodes recorded",
                              target="all", details=r))
    return results


BENCHMARKS = [Benchmark("reliability", bench_reliability)]
