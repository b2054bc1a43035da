"""Synthetic episodes for storage tests: small JPEGs whose pixels encode the frame number."""

from __future__ import annotations

import numpy as np
import simplejpeg

from storage.datadir import DataDir
from storage.schema import Command, DartNoise, EpisodeMeta, FrameRecord

PERIOD_NS = 50_000_000
TASKS = {"traverse_hallway": 0, "traverse_classroom": 1, "to_classroom": 2, "to_hallway": 3}


def jpeg_for(i: int, w: int = 64, h: int = 48) -> bytes:
    img = np.full((h, w, 3), (i * 7) % 256, dtype=np.uint8)
    img[:, : w // 2, 1] = 255 - (i * 7) % 256
    return simplejpeg.encode_jpeg(img, quality=95)


def frame(i: int, task: str = "to_classroom", t0: int = 1_000_000_000, env: str | None = None,
          dart: bool = False) -> FrameRecord:
    return FrameRecord(
        time_ns=t0 + i * PERIOD_NS, jpeg=jpeg_for(i),
        label=Command(round(0.01 * (i % 100) - 0.5, 6), 0.5, "expert"),
        executed=Command(round(0.01 * (i % 100) - 0.45, 6), 0.55, "expert"),
        task=task, task_index=TASKS[task],
        environment=env or ("hallway" if i < 30 else "classroom"),
        pose=(1.0 + 0.02 * i, 1.5, 0.01 * i),
        dart=DartNoise(1, 2.0, ((0.01, 0.0), (0.0, 0.02))) if dart else None)


def meta(data: DataDir, task: str = "to_classroom", mode: str = "expert", dart_iteration: int = 0,
         start_ns: int = 1_000_000_000) -> EpisodeMeta:
    return EpisodeMeta(id=data.new_episode_id(task), task=task, task_index=TASKS[task], mode=mode,
                       robot="sim", map="floor3", dart_iteration=dart_iteration,
                       start_time_ns=start_ns)


def record(data: DataDir, n: int = 50, task: str = "to_classroom", mode: str = "expert",
           dart_iteration: int = 0, outcome: str | None = "success", **kw):
    m = meta(data, task, mode, dart_iteration)
    rec = data.start_recording(m, **kw)
    for i in range(n):
        assert rec.put(frame(i, task, dart=(i == 0)))
    return data.finish_recording(rec, outcome)
