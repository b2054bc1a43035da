"""The action contract: steering and throttle in [-1, 1], mapped to Create 2 speeds."""

from __future__ import annotations

import math
from dataclasses import dataclass

MAX_ANGULAR_SPEED = 4.5  # rad/s at |steering| = 1 (paper Section IV-A)
MAX_LINEAR_SPEED = 0.5  # m/s at |throttle| = 1


@dataclass(frozen=True, slots=True)
class Action:
    """Steering > 0 turns left (counter-clockwise); throttle > 0 drives forward."""

    steering: float = 0.0
    throttle: float = 0.0

    def clipped(self) -> Action:
        return Action(_clip(self.steering), _clip(self.throttle))

    def is_finite(self) -> bool:
        return math.isfinite(self.steering) and math.isfinite(self.throttle)


STOP = Action(0.0, 0.0)


def _clip(v: float) -> float:
    return -1.0 if v < -1.0 else 1.0 if v > 1.0 else float(v)
