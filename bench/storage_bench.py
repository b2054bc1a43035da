"""Storage benchmarks: recorder throughput, stop latency, cache build, random frame reads."""

from __future__ import annotations

import io
import os
import random
import tempfile
import time
from pathlib import Path

import numpy as np
import simplejpeg
from mcap.writer import CompressionType, Writer
from PIL import Image

from bench import Benchmark, Result, rate
from sim.env import as_world, start_pose
from sim.render import Renderer
from storage.datadir import DataDir
from storage.mcap_file import EpisodeFile
from storage.schema import Command, EpisodeMeta, FrameRecord
from storage.training_view import Selection, training_view

FRAMES = 2400  # 80 s of 30 fps
PERIOD_NS = 33_333_333


def sim_jpegs(n: int = 64, size=(320, 240)) -> list[bytes]:
    """Real camera frames of floor 3 from poses along the hallway, as the robot sends them."""
    r = Renderer(as_world("floor3"), *size)
    x, y, yaw = start_pose(r.world, "traverse_hallway", None)
    return [simplejpeg.encode_jpeg(r.render((x + 0.3 * i, y, yaw + 0.05 * np.sin(i))), 90)
            for i in range(n)]


def frames(jpegs: list[bytes], n: int = FRAMES) -> list[FrameRecord]:
    cmd = Command(0.1, 0.6, "human")
    return [FrameRecord(i * PERIOD_NS, jpegs[i % len(jpegs)], cmd, cmd, "traverse_hallway", 0,
                        "hallway", (1.0 + 0.01 * i, 1.5, 0.0)) for i in range(n)]


def meta(data: DataDir) -> EpisodeMeta:
    return EpisodeMeta(data.new_episode_id("traverse_hallway"), "traverse_hallway", 0, "manual",
                       "sim", "floor3")


# Every writer below writes a new file and ends with fsync, so each is timed to the disk,
# not to the page cache (which takes a few hundred MB at memory speed, then throttles).
def _raw_write(path: Path, blobs: list[bytes]) -> float:
    """Seconds to write the blobs sequentially with plain file writes (1 MiB buffer)."""
    t = time.perf_counter()
    with open(path, "wb", buffering=1 << 20) as f:
        for b in blobs:
            f.write(b)
        f.flush()
        os.fsync(f.fileno())
    return time.perf_counter() - t


def _plain_mcap(path: Path, blobs: list[bytes]) -> float:
    t = time.perf_counter()
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE)
        w.start()
        cid = w.register_channel("/camera/image", "raw", 0)
        for i, b in enumerate(blobs):
            w.add_message(cid, i * PERIOD_NS, b, i * PERIOD_NS)
        w.finish()
        f.flush()
        os.fsync(f.fileno())
    return time.perf_counter() - t


def _recorder(data: DataDir, recs: list[FrameRecord]) -> float:
    t = time.perf_counter()
    rec = data.start_recording(meta(data), period_s=PERIOD_NS / 1e9, queue_frames=len(recs) + 1)
    for r in recs:
        rec.put(r)
    data.finish_recording(rec, "stopped")  # drains the queue, fsyncs, renames, catalogues
    assert rec.dropped == 0
    return time.perf_counter() - t


def bench_writer() -> list[Result]:
    jpegs = sim_jpegs()
    recs = frames(jpegs)
    blobs = [r.jpeg for r in recs]
    mb = sum(map(len, blobs)) / 1e6
    with tempfile.TemporaryDirectory() as tmp:
        data = DataDir(Path(tmp) / "data", database=f"sqlite:///{tmp}/bench.db")
        raw, plain, ours = [], [], []
        for i in range(5):  # interleaved, so the disk's state affects all three alike
            raw.append(_raw_write(Path(tmp) / f"raw{i}", blobs))
            plain.append(_plain_mcap(Path(tmp) / f"plain{i}.mcap", blobs))
            ours.append(_recorder(data, recs))
        # best of five: this VM's first touch of fresh memory and its disk are both noisy
        raw_s, plain_s, ours_s = min(raw), min(plain), min(ours)
    details = {"frames": FRAMES, "megabytes": round(mb, 1), "jpeg_kb": round(mb * 1e3 / FRAMES, 1),
               "plain_mcap_mb_s": round(mb / plain_s, 1),
               "plain_mcap_over_raw": round(raw_s / plain_s, 3)}
    return [
        Result("storage.writer throughput", FRAMES / ours_s, 600.0, "frames/s",
               "20 x a 30 fps stream (600 frames/s)", target=">= 1.0", details=details),
        Result("storage.writer bandwidth", mb / ours_s, mb / raw_s, "MB/s",
               "raw sequential file writes, same bytes", target=">= 0.5", details=details),
    ]


def bench_stop() -> list[Result]:
    """Stop to catalogued and readable, against saving the whole episode at stop."""
    recs = frames(sim_jpegs(), 900)  # 30 s at 30 fps
    with tempfile.TemporaryDirectory() as tmp:
        data = DataDir(Path(tmp) / "data", database=f"sqlite:///{tmp}/bench.db")
        ours = []
        for _ in range(5):
            rec = data.start_recording(meta(data), period_s=PERIOD_NS / 1e9)
            for r in recs:
                rec.put(r)
                if rec.accepted - rec.frames_written > 200:
                    time.sleep(0.001)  # a live recording: the writer keeps up
            while rec.frames_written < len(recs):
                time.sleep(0.001)
            t = time.perf_counter()
            ep = data.finish_recording(rec, "stopped")
            with data.open_episode(ep.id) as v:
                v.frame(len(recs) - 1)
            ours.append(time.perf_counter() - t)
        base = []
        for i in range(3):
            t = time.perf_counter()
            with open(Path(tmp) / f"save{i}.mcap", "wb") as f:
                w = EpisodeFile(f, meta(data))
                for r in recs:
                    w.write(r)
                w.flush()
                os.fsync(f.fileno())
            base.append(time.perf_counter() - t)
    return [Result("storage.stop to readable", 1e3 * float(np.median(ours)),
                   1e3 * float(np.median(base)), "ms", "writing the episode at stop",
                   higher_is_better=False, target="< 100 ms",
                   details={"frames": len(recs)})]


def bench_reads() -> list[Result]:
    """Cache build, and random frame reads for review against scanning to the frame."""
    jpegs = sim_jpegs()
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        data = DataDir(Path(tmp) / "data", database=f"sqlite:///{tmp}/bench.db")
        ids = []
        for _ in range(4):
            rec = data.start_recording(meta(data), period_s=PERIOD_NS / 1e9, queue_frames=1000)
            for r in frames(jpegs, 600):
                rec.put(r)
            ids.append(data.finish_recording(rec, "stopped").id)
        t = time.perf_counter()
        v = training_view(data, Selection(), (128, 96), ("hallway", "classroom"))
        build_fps = len(v) / (time.perf_counter() - t)
        pil = rate(lambda: [np.asarray(Image.open(io.BytesIO(j)).convert("RGB").resize((128, 96)))
                            for j in jpegs[:16]]) * 16
        out.append(Result("storage.cache build", build_fps, pil, "frames/s",
                          "decode + resize with Pillow alone (no reading, no writing)",
                          details={"frames": len(v), "size": "128x96"}))
        view = data.open_episode(ids[0])
        rng = random.Random(0)
        n = len(view.reader)
        direct = rate(lambda: view.frame(rng.randrange(n)))

        def scan():
            i = rng.randrange(n)
            for f in view.reader.frames():
                if f.index == i:
                    return f

        out.append(Result("storage.random frame read", direct, rate(scan), "frames/s",
                          "scanning the file to the frame", details={"frames": n}))
        view.close()
    return out


BENCHMARKS = [Benchmark("storage.writer", bench_writer), Benchmark("storage.stop", bench_stop),
              Benchmark("storage.reads", bench_reads)]
