"""DART iterations in the catalog: recording one and what collecting under one means. The
page's *apply* (an estimate job's result) and `smil dart` (its own estimates) both record
through here, so a row means the same whoever wrote it: `checkpoint_id` is the catalogued
checkpoint Σ̂ was estimated with, and iteration 0, the noise-free one, is always on record."""

from __future__ import annotations

from app.dart_noise import DartSettings
from errors import SmilError, UsageError
from storage.datadir import DataDir
from storage.models import DartIteration

ZERO = [[0.0, 0.0], [0.0, 0.0]]


class IterationExists(SmilError):
    """The iteration is on record already (HTTP 409): estimate again for the next one."""


def record_iteration(data: DataDir, row: DartIteration, replace: bool = False) -> DartIteration:
    """Record `row` (iteration 0 first, if nothing is on record). `replace`: an interrupted
    run's row for the same iteration gives way; else such a row is refused."""
    known = {i.iteration: i for i in data.catalog.dart_iterations()}
    if not known and row.iteration != 0:
        data.catalog.put(DartIteration(iteration=0, alpha=row.alpha, horizon=0.0,
                                       sigma_hat=ZERO, sigma_alpha=ZERO))
    old = known.get(row.iteration)
    if old is not None and not replace:
        raise IterationExists(f"iteration {row.iteration} exists already; estimate again")
    if old is not None:
        row.id = old.id
    return data.catalog.put(row)


def from_estimate(iteration: int, estimate: dict, checkpoint_id: str) -> DartIteration:
    """The row for an estimate (`trainer.dart.Estimate.to_dict()` plus its held-out
    `episodes`), made with the catalogued checkpoint `checkpoint_id`."""
    return DartIteration(iteration=iteration, alpha=estimate["alpha"], horizon=estimate["horizon"],
                         sigma_hat=estimate["sigma_hat"], sigma_alpha=estimate["sigma_alpha"],
                         checkpoint_id=checkpoint_id, samples=estimate["samples"],
                         episodes=estimate["episodes"])


def settings_for(data: DataDir, k: int) -> DartSettings:
    """What iteration k collects with: no noise at 0, the catalogued Σ_α after."""
    if k == 0:
        return DartSettings(enabled=False, iteration=0)
    if k < 0:
        raise UsageError(f"a DART iteration is 0 or more, got {k}")
    iterations = {i.iteration: i for i in data.catalog.dart_iterations()}
    it = iterations.get(k)
    if it is None:
        have = ", ".join(map(str, sorted(iterations))) or "none"
        raise UsageError(f"no DART iteration {k} in the catalog of {data.root} (have: {have}); "
                         "estimate it first (smil dart-estimate, or the page's DART panel)")
    return DartSettings(enabled=True, alpha=it.alpha, iteration=k,
                        sigma=tuple(tuple(row) for row in it.sigma_alpha))
