"""DART noise at collection: executed = clip(label + n), n ~ N(0, Σ), seeded; the recorded
label stays the supervisor's clean command."""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass

import numpy as np

from sim.actions import Action
from storage.schema import DartNoise


@dataclass(frozen=True)
class DartSettings:
    enabled: bool = False
    alpha: float = 2.0
    iteration: int = 0
    sigma: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))

    def noise_record(self) -> DartNoise:
        return DartNoise(self.iteration, self.alpha, self.sigma if self.enabled else
                         ((0.0, 0.0), (0.0, 0.0)))


class DartNoiser:
    """Thread-safe: the API changes the settings, the control loop perturbs commands."""

    def __init__(self, seed: int = 0):
        self._lock = threading.Lock()
        self._settings = DartSettings()
        self._chol = np.zeros((2, 2))
        self._rng = np.random.default_rng(seed)
        self.version = 0  # bumps on every change, so the recorder writes /dart/noise once

    @property
    def settings(self) -> DartSettings:
        return self._settings

    def configure(self, settings: DartSettings, seed: int | None = None) -> None:
        sigma = np.asarray(settings.sigma, dtype=np.float64)
        if sigma.shape != (2, 2) or not np.allclose(sigma, sigma.T):
            raise ValueError("sigma must be a symmetric 2x2 matrix")
        eig = np.linalg.eigvalsh(sigma)
        if eig.min() < -1e-12:
            raise ValueError(f"sigma must be positive semi-definite (eigenvalues {eig.tolist()})")
        # a factor L with L Lᵀ = Σ that also works for singular Σ
        vals, vecs = np.linalg.eigh(sigma)
        chol = vecs @ np.diag(np.sqrt(np.clip(vals, 0, None)))
        plain = tuple(tuple(float(v) for v in row) for row in sigma)  # JSON-ready floats
        with self._lock:
            self._settings = dataclasses.replace(settings, sigma=plain)
            self._chol = chol
            if seed is not None:
                self._rng = np.random.default_rng(seed)
            self.version += 1

    def perturb(self, label: Action) -> Action:
        """What the robot executes for a supervisor's label."""
        with self._lock:
            if not self._settings.enabled:
                return label
            n = self._chol @ self._rng.standard_normal(2)
        return Action(float(np.clip(label.steering + n[0], -1, 1)),
                      float(np.clip(label.throttle + n[1], -1, 1)))
