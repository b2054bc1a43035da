"""Server benchmarks on loopback: camera latency and delivered rate with 1 and 8 viewers,
the control loop's period while streaming and recording, teleop command to actuation.

The server runs in this process; the viewers and the driver run in a second process, so
the measurement does not share the server's interpreter.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import numpy as np

from bench import Benchmark, Result, rate

SECONDS = 6.0

CLIENT = textwrap.dedent("""
    import json, sys, threading, time
    from websockets.sync.client import connect
    url, viewers, seconds, drive = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4] == "1"
    frames = [[] for _ in range(viewers)]
    sent = []
    def view(i):
        with connect(url + "/ws/camera?token=bench", max_size=None) as ws:
            end = time.time() + seconds
            while time.time() < end:
                m = ws.recv(timeout=5)
                now = time.time_ns()
                seq = int.from_bytes(m[0:8], "little")
                cap = int.from_bytes(m[8:16], "little")
                snd = int.from_bytes(m[16:24], "little")
                frames[i].append((seq, cap, snd, now))
    def driver():
        with connect(url + "/ws/teleop?token=bench") as ws:
            end, k = time.time() + seconds, 0
            while time.time() < end:
                k += 1
                s = (k % 997) / 2000.0   # a distinct command each time, to match on the robot
                sent.append((s, time.time_ns()))
                ws.send(json.dumps({"steering": s, "throttle": 0.0}))
                time.sleep(1 / 30)
    threads = [threading.Thread(target=view, args=(i,)) for i in range(viewers)]
    if drive:
        threads.append(threading.Thread(target=driver))
    for t in threads: t.start()
    for t in threads: t.join()
    print(json.dumps({"frames": frames, "sent": sent}))
""")


def _start(tmp: Path):
    import socket

    import uvicorn

    from app.assembly import ServeConfig, build

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    app, state, _ = build(ServeConfig(port=port, data=tmp / "data", viser=False), "bench")
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning",
                                           ws_ping_interval=None))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    return f"ws://127.0.0.1:{port}", state, server, thread


def _run_clients(url: str, viewers: int, drive: bool) -> dict:
    p = subprocess.run([sys.executable, "-c", CLIENT, url, str(viewers), str(SECONDS),
                        "1" if drive else "0"], capture_output=True, text=True, timeout=120)
    if p.returncode != 0:
        raise RuntimeError(f"bench client failed: {p.stderr[-2000:]}")
    return json.loads(p.stdout)


def _case(state, url: str, viewers: int) -> dict:
    """Stream to `viewers` while recording and driving; returns the measured figures."""
    loop = state.loop
    state.loop.timer = type(loop.timer)()  # a fresh window for this case
    published0 = state.hub.published
    loop.start_recording("traverse_hallway")
    t0 = time.time_ns()
    out = _run_clients(url, viewers, drive=True)
    t1 = time.time_ns()
    episode = loop.stop_recording("stopped")
    published = state.hub.published - published0
    lat, delivered = [], []
    for frames in out["frames"]:
        inside = [f for f in frames if t0 <= f[1] <= t1]
        lat += [(now - cap) / 1e6 for _, cap, _, now in inside]
        if frames:
            span = frames[-1][0] - frames[0][0] + 1  # frames the server produced meanwhile
            delivered.append(len({f[0] for f in frames}) / span)
    periods = loop.timer.periods_s() * 1e3
    # teleop: match each sent command to its actuation on the robot by value
    acts = list(state.robot.actuations)
    act_ns: dict[float, list[int]] = {}
    for a, ns in acts:
        act_ns.setdefault(round(a.steering, 6), []).append(ns)
    teleop = []
    for s, sent_ns in out["sent"]:
        later = [ns for ns in act_ns.get(round(s, 6), []) if ns >= sent_ns]
        if later:
            teleop.append((min(later) - sent_ns) / 1e6)
    return {"latency_p50": float(np.percentile(lat, 50)), "latency_p99": float(np.percentile(lat, 99)),
            "delivered": float(np.mean(delivered)), "period_p99": float(np.percentile(periods, 99)),
            "period_p50": float(np.percentile(periods, 50)), "teleop_p99": float(np.percentile(teleop, 99)),
            "teleop_p50": float(np.percentile(teleop, 50)), "teleop_matched": len(teleop),
            "teleop_sent": len(out["sent"]), "published": published,
            "recorded_frames": episode.frames, "recorded_dropped": episode.dropped}


def bench_server() -> list[Result]:
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        url, state, server, thread = _start(Path(tmp))
        try:
            time.sleep(1.0)  # warm up: compiled kernels, first frames
            target_ms = state.loop.period * 1e3
            for viewers in (1, 8):
                r = _case(state, url, viewers)
                details = {k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()}
                results += [
                    Result(f"app.camera latency p50 ({viewers} viewers)", r["latency_p50"],
                           target_ms, "ms", "one frame period", higher_is_better=False,
                           target="< 33 ms", details=details),
                    Result(f"app.camera latency p99 ({viewers} viewers)", r["latency_p99"],
                           target_ms, "ms", "one frame period", higher_is_better=False),
                    Result(f"app.camera delivered/produced ({viewers} viewers)", r["delivered"],
                           1.0, "ratio", "every frame", target="1.0"),
                    Result(f"app.loop period p99 ({viewers} viewers, recording)", r["period_p99"],
                           target_ms, "ms", "the target period", higher_is_better=False,
                           target=f"<= {target_ms + 2:.0f} ms"),
                    Result(f"app.teleop to actuation p99 ({viewers} viewers)", r["teleop_p99"],
                           target_ms, "ms", "one control period (the loop acts at its next tick)",
                           higher_is_better=False, target=f"<= {target_ms:.0f} ms"),
                ]
        finally:
            server.should_exit = True
            thread.join(timeout=10)
    return results


LOOP_WINDOW_S = 20.0


def _loop_window(state, seconds: float) -> np.ndarray:
    """The control loop's periods (ms) over a fresh window of `seconds`."""
    state.loop.timer = type(state.loop.timer)()
    time.sleep(seconds)
    return state.loop.timer.periods_s() * 1e3


SLEEPING_THREADS = {"OMP_WAIT_POLICY": "PASSIVE"}  # a job's idle OpenMP threads sleep


def _window_beside_job(state, extra_env: dict[str, str]) -> tuple[np.ndarray, list[float]]:
    """The loop's periods (ms) while a training job trains with `extra_env` added to its
    environment (a job inherits the server's), and the job's images/s over that window."""
    saved = {k: os.environ.get(k) for k in extra_env}
    os.environ.update(extra_env)
    try:
        job = state.jobs.submit("train", {"epochs": 1000})
    finally:
        for k, v in saved.items():  # the server's own environment as it was
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    deadline = time.monotonic() + 120
    while not state.jobs.events(job.id)[0] and time.monotonic() < deadline:
        time.sleep(0.2)  # wait until it trains (torch imported, view built)
    state.loop.reset_robot("traverse_hallway", 0)
    periods = _loop_window(state, LOOP_WINDOW_S)
    events, _ = state.jobs.events(job.id)
    state.jobs.cancel(job.id)
    while state.jobs.running() and time.monotonic() < deadline + 60:
        time.sleep(0.2)
    return periods, [e["images_per_s"] for e in events if e.get("type") == "step"]


def bench_loop_beside_training() -> list[Result]:
    """The control loop's period p99 while a training job runs beside the server, against
    the same window without it, in one run; and the same with the job's idle OpenMP threads
    sleeping instead of spinning (`OMP_WAIT_POLICY=PASSIVE`, which the test suite's
    workers use), with what that costs the job. The robot drives with the expert
    throughout. (2026-12-24, two runs: the loop kept its period either way and the job lost
    1 to 18 % of its speed, so jobs are started with the library's default.)"""
    from app.dart_noise import DartSettings
    from app.expert_recording import Demo, record_demos
    from sim.tasks import TASKS

    with tempfile.TemporaryDirectory() as tmp:
        url, state, server, thread = _start(Path(tmp))
        try:
            record_demos(state.data, state.robot.world.spec,
                         [Demo(task, 1000 * i + e) for i, task in enumerate(TASKS) for e in range(2)],
                         DartSettings())
            state.loop.reset_robot("traverse_hallway", 0)
            state.loop.set_mode("expert")
            time.sleep(1.0)
            alone = _loop_window(state, LOOP_WINDOW_S)
            beside, ips = _window_beside_job(state, {})
            sleeping, ips_sleeping = _window_beside_job(state, SLEEPING_THREADS)
            state.jobs.shutdown()
        finally:
            server.should_exit = True
            thread.join(timeout=10)
    p99 = lambda a: float(np.percentile(a, 99))  # noqa: E731
    median = lambda a: round(float(np.median(a)), 0) if a else 0.0  # noqa: E731
    details = {"window_s": LOOP_WINDOW_S, "server_omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
               "cycles_alone": len(alone), "cycles_beside": len(beside),
               "cycles_beside_sleeping": len(sleeping),
               "p50_alone_ms": round(float(np.median(alone)), 2),
               "p50_beside_ms": round(float(np.median(beside)), 2),
               "p50_beside_sleeping_ms": round(float(np.median(sleeping)), 2),
               "max_alone_ms": round(float(alone.max()), 1), "max_beside_ms": round(float(beside.max()), 1),
               "max_beside_sleeping_ms": round(float(sleeping.max()), 1),
               "job_images_per_s": median(ips)}
    return [Result("app.loop period p99 beside a training job", p99(beside), p99(alone), "ms",
                   "the same loop without the job", higher_is_better=False, target=">= 0.9",
                   details=details),
            Result("app.loop period p99 beside a training job whose idle threads sleep",
                   p99(sleeping), p99(alone), "ms", "the same loop without the job",
                   higher_is_better=False),
            Result("app.training images/s beside the server, idle threads sleeping",
                   median(ips_sleeping), median(ips), "images/s", "the same job as started")]


def bench_status() -> list[Result]:
    """The status document (10 a second to each page) built from typed models and encoded,
    against encoding the same document held as a plain dict: what the types cost."""
    import json

    from app.assembly import ServeConfig, build
    from app.server import STATUS_HZ, status_of

    with tempfile.TemporaryDirectory() as tmp:
        _, state, _ = build(ServeConfig(data=Path(tmp) / "data", viser=False), "bench")
        try:
            plain = status_of(state).model_dump(mode="json")
            typed_rate = rate(lambda: json.dumps(status_of(state).model_dump(mode="json")))
            plain_rate = rate(lambda: json.dumps(plain))
        finally:
            state.robot.disconnect()
    share = 8 * STATUS_HZ / typed_rate  # of one core, with eight pages open
    return [Result("app.status messages/s (typed, built and encoded)", typed_rate, plain_rate,
                   "msg/s", "encoding the same dict", target="a small share of a core",
                   details={"ms_per_message": round(1e3 / typed_rate, 3),
                            "core_share_8_pages": round(share, 4)})]


BENCHMARKS = [Benchmark("app.server", bench_server), Benchmark("app.status", bench_status),
              Benchmark("app.loop_beside_training", bench_loop_beside_training)]
