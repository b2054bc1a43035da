"""A cycle timer: names and times each section of a loop, keeps recent history."""

from __future__ import annotations

import threading
import time
from collections import deque
from contextlib import contextmanager

import numpy as np


class CycleTimer:
    """`with timer.section("decide"): ...` inside a cycle; `timer.cycle_done()` at its end.

    Keeps the last `window` cycles: the loop period (start to start) and each section's
    duration, summarised by `stats()` as milliseconds (mean, p50, p99) and the rate.
    """

    def __init__(self, window: int = 400):
        self._lock = threading.Lock()
        self._periods: deque[float] = deque(maxlen=window)
        self._sections: dict[str, deque[float]] = {}
        self._window = window
        self._last_start: float | None = None
        self._current: dict[str, float] = {}

    def start_cycle(self) -> None:
        now = time.perf_counter()
        with self._lock:
            if self._last_start is not None:
                self._periods.append(now - self._last_start)
        self._last_start = now
        self._current = {}

    @contextmanager
    def section(self, name: str):
        t = time.perf_counter()
        try:
            yield
        finally:
            self._current[name] = self._current.get(name, 0.0) + time.perf_counter() - t

    def cycle_done(self) -> None:
        with self._lock:
            for name, dt in self._current.items():
                self._sections.setdefault(name, deque(maxlen=self._window)).append(dt)

    def stats(self) -> dict:
        with self._lock:
            periods = np.array(self._periods)
            sections = {k: np.array(v) for k, v in self._sections.items()}
        out = {"hz": 0.0, "period_p50_ms": 0.0, "period_p99_ms": 0.0, "sections": {}}
        if len(periods):
            out["hz"] = round(1.0 / float(periods.mean()), 2)
            out["period_p50_ms"] = round(1e3 * float(np.percentile(periods, 50)), 3)
            out["period_p99_ms"] = round(1e3 * float(np.percentile(periods, 99)), 3)
        for k, v in sections.items():
            out["sections"][k] = {"mean_ms": round(1e3 * float(v.mean()), 3),
                                  "p99_ms": round(1e3 * float(np.percentile(v, 99)), 3)}
        return out

    def periods_s(self) -> np.ndarray:
        with self._lock:
            return np.array(self._periods)
