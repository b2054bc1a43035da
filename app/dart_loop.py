"""The automated DART loop in the simulator (Laskey et al. 2017), one iteration at a time.

Iteration k collects with the Σ_α the catalog holds for k (k = 0: no noise). Then a policy
is trained on iterations 0..k, Σ̂ is estimated on its held-out episodes, shrunk to Σ_α and
recorded as iteration k + 1. `smil dart` and `smil experiment table2` both run it; each
call is one step, so an interrupted loop goes on from the last finished iteration.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from app.checkpoints import checkpoint_path, new_id, register_checkpoint
from app.collection import PerTask, collect_episodes, set_aside
from app.dart_iterations import ZERO, from_estimate, record_iteration, settings_for
from app.dart_noise import MAX_ALPHA
from errors import UsageError
from storage.datadir import DataDir
from storage.models import DartIteration


@dataclass(frozen=True)
class DartPlan:
    iterations: int
    episodes: PerTask  # per task and iteration (or a count for each task)
    alpha: float = 2.0
    preset: str = "cpu-quick"
    epochs: int | None = None  # of the policy each Σ̂ is estimated with
    per_task: bool = False
    seed: int = 0
    size: tuple[int, int] = (320, 240)
    appearance: str = "fixed"
    clutter: str = "fixed"  # random: loose obstacles rearranged per episode group (sim/clutter.py)
    starts: str = "table1"  # spread: the goal tasks start anywhere near their goal (sim/spread_starts.py)
    doors: str = "square"  # how the expert takes doors (sim/tasks.DOOR_RULES)

    def __post_init__(self):
        if not 0 <= self.alpha <= MAX_ALPHA:
            raise UsageError(f"alpha must be in [0, {MAX_ALPHA:g}], got {self.alpha}")


def collect_iteration(data: DataDir, floors: list, plan: DartPlan, k: int, log=sys.stderr) -> dict:
    """Iteration k's expert episodes, spread over the floors. Episodes of k left by an
    interrupted run are set aside first (deleted, restorable), so k is collected whole."""
    from sim.tasks import TASKS

    if k == 0 and not data.catalog.dart_iterations():  # the noise-free iteration, on record
        record_iteration(data, DartIteration(iteration=0, alpha=plan.alpha, horizon=0.0,
                                             sigma_hat=ZERO, sigma_alpha=ZERO))
    set_aside(data, [e.id for e in data.catalog.episodes() if e.dart_iteration == k], f"DART {k}", log)
    outcomes = collect_episodes(data, floors, plan.episodes, TASKS, settings_for(data, k),
                                seed=plan.seed + 100_000 * k, size=plan.size,
                                appearance=plan.appearance, log=log, desc=f"DART {k}: collect",
                                clutter=plan.clutter, starts=plan.starts, doors=plan.doors)
    return {"iteration": k, "episodes": sum(outcomes.values()), "outcomes": outcomes}


def estimate_iteration(data: DataDir, plan: DartPlan, k: int, progress: bool = True) -> dict:
    """Train on iterations 0..k (the checkpoint catalogued as `dart-...`, like a job's),
    estimate Σ̂ on the held-out episodes, record k + 1."""
    from sim.tasks import ENVIRONMENTS
    from storage.training_view import Selection, training_view
    from trainer.config import make_config
    from trainer.dart import estimate
    from trainer.runtime import PolicyRuntime
    from trainer.train import train

    cfg = make_config("smil", plan.preset, epochs=plan.epochs, seed=plan.seed)
    view = training_view(data, Selection(dart_iterations=tuple(range(k + 1))), cfg.input_size,
                         ENVIRONMENTS, cfg.val_fraction, cfg.seed)
    checkpoint_id = new_id("dart")
    path = checkpoint_path(data, checkpoint_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    result = train(view, cfg, path, progress=progress)
    register_checkpoint(data, result.checkpoint, "trained", checkpoint_id)
    est = estimate(PolicyRuntime.load(result.checkpoint), view, plan.alpha,
                   per_task=plan.per_task).to_dict()
    est["episodes"] = sorted({view.episode_ids[i] for i in set(view.episode_index[view.val_indices])})
    # an interrupted run may have left k + 1: this estimate replaces it
    record_iteration(data, from_estimate(k + 1, est, checkpoint_id), replace=True)
    return {"iteration": k, "val_loss": result.metrics.get("val_loss"), "next": k + 1,
            "checkpoint_id": checkpoint_id, **est}


def split_episodes(total: int, iterations: int) -> list[int]:
    """`total` episodes per task over the iterations, as evenly as whole episodes allow
    (the earlier iterations get the remainder)."""
    base, extra = divmod(total, iterations)
    return [base + (k < extra) for k in range(iterations)]
