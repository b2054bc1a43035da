"""Benchmarks of every package, run by `smil bench` (and `make bench`).

Each benchmark measures the thing and its baseline in the same run and reports the ratio,
so a noisy machine moves both. Timings are never asserted in tests.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Result:
    name: str
    value: float
    baseline: float
    unit: str
    baseline_name: str
    higher_is_better: bool = True
    target: str | None = None
    details: dict | None = None

    @property
    def ratio(self) -> float:
        if self.higher_is_better:
            return self.value / self.baseline if self.baseline else float("inf")
        return self.baseline / self.value if self.value else float("inf")

    def to_dict(self) -> dict:
        return asdict(self) | {"ratio": round(self.ratio, 4)}


@dataclass(frozen=True)
class Benchmark:
    name: str
    run: Callable[[], list[Result]]


def rate(fn: Callable[[], object], min_time: float = 1.0, min_calls: int = 5) -> float:
    """Calls per second of fn, timed over at least min_time seconds after one warm-up."""
    fn()
    calls, start = 0, time.perf_counter()
    while True:
        fn()
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_time and calls >= min_calls:
            return calls / elapsed


def run_benchmarks(benchmarks: list[Benchmark], progress=None) -> list[Result]:
    results = []
    for b in benchmarks:
        if progress:
            print(f"bench: {b.name} ...", file=progress, flush=True)
        results += b.run()
    return results


def _all() -> list[Benchmark]:
    from bench import (
        app_bench,
        ddp_bench,
        eval_bench,
        precision_bench,
        reliability_bench,
        sim_bench,
        storage_bench,
        trainer_bench,
    )

    return (sim_bench.BENCHMARKS + storage_bench.BENCHMARKS + app_bench.BENCHMARKS
            + trainer_bench.BENCHMARKS + ddp_bench.BENCHMARKS + eval_bench.BENCHMARKS
            + precision_bench.BENCHMARKS + reliability_bench.BENCHMARKS)


BENCHMARKS: list[Benchmark] = _all()
