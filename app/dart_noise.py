"""DART noise at collection: executed = clip(label + n), n ~ N(0, Σ), seeded; the recorded
label stays the supervisor's clean command.

Every setting is bounded here, whoever sets it (the API, `smil collect`, `smil dart`): a Σ
with a variance above MAX_VARIANCE (a standard deviation of full scale) is not a
perturbation but a random drive, and a value that cannot be stored or shown is refused
before it reaches the loop.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass

import numpy as np

from errors import SmilError
from sim.actions import Action
from storage.schema import MAX_DART_ITERATION, DartNoise

MAX_VARIANCE = 1.0  # per command axis: σ = 1 is already the whole [-1, 1] range
MAX_ALPHA = 1000.0


class DartSettingsError(SmilError, ValueError):
    """Settings the noise injector refuses (HTTP 422), naming the field."""


@dataclass(frozen=True)
class DartSettings:
    enabled: bool = False
    alpha: float = 2.0
    iteration: int = 0
    sigma: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))

    def noise_record(self) -> DartNoise:
        return DartNoise(self.iteration, self.alpha, self.sigma if self.enabled else
                         ((0.0, 0.0), (0.0, 0.0)))


def check_settings(settings: DartSettings) -> np.ndarray:
    """Σ as an array once every field is in range; DartSettingsError naming the field."""
    if not isinstance(settings.alpha, int | float) or not math.isfinite(settings.alpha) \
            or not 0.0 <= settings.alpha <= MAX_ALPHA:
        raise DartSettingsError(f"alpha must be a number in [0, {MAX_ALPHA:g}], got {settings.alpha!r}")
    if isinstance(settings.iteration, bool) or not isinstance(settings.iteration, int) \
            or not 0 <= settings.iteration <= MAX_DART_ITERATION:
        raise DartSettingsError(f"iteration must be an integer in [0, {MAX_DART_ITERATION}], "
                                f"got {settings.iteration!r}")
    try:
        sigma = np.asarray(settings.sigma, dtype=np.float64)
    except (TypeError, ValueError):
        raise DartSettingsError("sigma must be a 2x2 matrix of numbers") from None
    if sigma.shape != (2, 2):
        raise DartSettingsError(f"sigma must be a 2x2 matrix, got shape {sigma.shape}")
    if not np.isfinite(sigma).all():
        raise DartSettingsError("sigma must hold finite numbers")
    if np.abs(sigma).max() > MAX_VARIANCE:
        raise DartSettingsError(f"sigma's entries must be within ±{MAX_VARIANCE:g} (a variance "
                                f"of {MAX_VARIANCE:g} is a full-scale standard deviation)")
    if not np.allclose(sigma, sigma.T):
        raise DartSettingsError("sigma must be a symmetric 2x2 matrix")
    eig = np.linalg.eigvalsh(sigma)
    if eig.min() < -1e-12:
        raise DartSettingsError(f"sigma must be positive semi-definite (eigenvalues {eig.tolist()})")
    return sigma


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
        sigma = check_settings(settings)
        if seed is not None and not 0 <= seed < 2**64:
            raise DartSettingsError(f"seed must be in [0, 2^64), got {seed}")
        # a factor L with L Lᵀ = Σ that also works for singular Σ
        vals, vecs = np.linalg.eigh(sigma)
        chol = vecs @ np.diag(np.sqrt(np.clip(vals, 0, None)))
        plain = tuple(tuple(float(v) for v in row) for row in sigma)  # JSON-ready floats
        with self._lock:
            self._settings = dataclasses.replace(settings, alpha=float(settings.alpha), sigma=plain)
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
