"""DART (Laskey et al., CoRL 2017) with the choices the paper leaves open (docs/trainer.md, "DART").

Estimate, on supervisor trajectories held out from training and with the policy in eval
mode, Σ̂ = mean over trajectories of (1/T_e) Σ_t (π_θ(x_t) − π*(x_t))(π_θ(x_t) − π*(x_t))ᵀ
(the mean is not subtracted: bias counts as noise), then shrink it as the paper states:
Σ_α = α / (T · tr Σ̂) · Σ̂, so that tr Σ_α = α / T, plus a small εI to stay positive
semi-definite. The public DART code used the raw Σ̂; both are kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from errors import UsageError
from sim.tasks import TASKS
from storage.training_view import SelectionError, TrainingView
from trainer.runtime import PolicyRuntime

EPSILON = 1e-6
MIN_TRACE = 1e-12


@dataclass(frozen=True)
class DartEstimate:
    sigma_hat: np.ndarray  # (2, 2)
    sigma_alpha: np.ndarray  # (2, 2)
    alpha: float
    horizon: float  # T: mean steps per trajectory
    samples: int
    trajectories: int
    per_task: dict[str, tuple[np.ndarray, np.ndarray]] | None = None  # task -> (Σ̂, Σ_α)

    def to_dict(self) -> dict:
        d = {"sigma_hat": self.sigma_hat.tolist(), "sigma_alpha": self.sigma_alpha.tolist(),
             "alpha": self.alpha, "horizon": self.horizon, "samples": self.samples,
             "trajectories": self.trajectories,
             "trace_hat": float(np.trace(self.sigma_hat)),
             "trace_alpha": float(np.trace(self.sigma_alpha))}
        if self.per_task:
            d["per_task"] = {t: {"sigma_hat": h.tolist(), "sigma_alpha": a.tolist()}
                             for t, (h, a) in self.per_task.items()}
        return d


def trajectory_covariance(errors: list[np.ndarray]) -> np.ndarray:
    """Σ̂ from per-trajectory error arrays (T_e, 2): each averaged over its own length,
    then the trajectories averaged. No mean is subtracted."""
    errors = [np.asarray(e, dtype=np.float64) for e in errors if len(e)]
    if not errors:
        raise SelectionError("no trajectory has any samples")
    return np.mean([e.T @ e / len(e) for e in errors], axis=0)


def shrink(sigma_hat: np.ndarray, alpha: float, horizon: float) -> np.ndarray:
    """Σ_α = α / (T tr Σ̂) Σ̂ + εI. A vanishing trace gives no direction: the noise is then
    isotropic with the same total, α / T."""
    if alpha < 0 or horizon <= 0:
        raise UsageError(f"need alpha >= 0 and T > 0, got alpha={alpha}, T={horizon}")
    sigma_hat = np.asarray(sigma_hat, dtype=np.float64)
    dim = sigma_hat.shape[0]
    tr = float(np.trace(sigma_hat))
    if tr < MIN_TRACE:
        base = np.eye(dim) * (alpha / horizon / dim)
    else:
        base = alpha / (horizon * tr) * sigma_hat
    base = 0.5 * (base + base.T)  # exactly symmetric
    return base + EPSILON * np.eye(dim)


def policy_errors(runtime: PolicyRuntime, view: TrainingView, indices: np.ndarray,
                  batch: int = 512) -> np.ndarray:
    """π_θ(x) − π*(x) on the given rows of the view (the policy in eval mode)."""
    out = np.empty((len(indices), 2))
    for i in range(0, len(indices), batch):
        rows = np.sort(indices[i:i + batch])
        images = np.ascontiguousarray(view.images[rows])
        pred = runtime.act_batch(images, view.task_index[rows])
        out[i:i + len(rows)] = pred - view.actions[rows]
    return out


def estimate(runtime: PolicyRuntime, view: TrainingView, alpha: float = 2.0,
             indices: np.ndarray | None = None, per_task: bool = False) -> DartEstimate:
    """Σ̂ and Σ_α on held-out supervisor trajectories (the view's validation episodes by
    default: estimating on training samples underestimates the error)."""
    idx = view.val_indices if indices is None else np.asarray(indices)
    if len(idx) == 0:
        raise SelectionError("no held-out samples: the view has no validation episodes")
    idx = np.sort(idx)
    errors = policy_errors(runtime, view, idx)
    episodes = view.episode_index[idx]
    trajs = [errors[episodes == e] for e in np.unique(episodes)]
    sigma_hat = trajectory_covariance(trajs)
    horizon = float(np.mean([len(t) for t in trajs]))
    tasks_out = None
    if per_task:
        tasks_out = {}
        for t, name in enumerate(TASKS):
            sel = view.task_index[idx] == t
            if sel.any():
                tt = [errors[sel & (episodes == e)] for e in np.unique(episodes[sel])]
                h = trajectory_covariance(tt)
                tasks_out[name] = (h, shrink(h, alpha, float(np.mean([len(x) for x in tt]))))
    return DartEstimate(sigma_hat, shrink(sigma_hat, alpha, horizon), alpha, horizon, len(idx),
                        len(trajs), tasks_out)
