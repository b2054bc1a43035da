"""The scripted expert as a safety driver: it watches a policy drive and takes over as a
person would (HG-DAgger, Kelly et al. 2019), for `smil dagger` and `smil eval
--safety-driver expert`.

It takes over when the policy's command departs from its own by more than a threshold, or
when the policy's command held for LOOKAHEAD_S would hit something, and hands back once
the policy's command has agreed with its own (and is safe) for HAND_BACK_S. While it
drives, its command is both what the robot executes and the frame's label.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.actions import Action
from sim.dynamics import step_poses
from sim.expert import Expert
from sim.world import World

DEPART_STEERING = 0.35  # of full scale
DEPART_THROTTLE = 0.5
LOOKAHEAD_S = 0.6
HAND_BACK_S = 0.5
PREDICT_DT = 0.1  # s between the predicted poses


@dataclass(frozen=True)
class SafetySettings:
    steering: float = DEPART_STEERING
    throttle: float = DEPART_THROTTLE
    lookahead_s: float = LOOKAHEAD_S
    hand_back_s: float = HAND_BACK_S


class SafetyDriver:
    """One robot's watcher: `decide(pose, policy)` each control step gives the command to
    execute and whether the expert is driving it."""

    def __init__(self, world: World, expert: Expert, dt: float,
                 settings: SafetySettings | None = None):
        self.world, self.expert, self.dt = world, expert, dt
        self.s = settings or SafetySettings()
        self.intervening = False
        self.interventions = 0
        self._agreed_s = 0.0

    def departs(self, policy: Action, expert: Action) -> bool:
        return (abs(policy.steering - expert.steering) > self.s.steering
                or abs(policy.throttle - expert.throttle) > self.s.throttle)

    def would_hit(self, pose, policy: Action) -> bool:
        """The policy's command, held for the lookahead, runs into a wall or obstacle."""
        if policy.throttle == 0.0:
            return False
        p = np.array([pose], dtype=float)
        a = np.array([[policy.steering, policy.throttle]])
        for _ in range(max(1, round(self.s.lookahead_s / PREDICT_DT))):
            p, blocked = step_poses(self.world, p, a, PREDICT_DT)
            if blocked[0]:
                return True
        return False

    def decide(self, pose, policy: Action) -> tuple[Action, bool]:
        expert = self.expert.act(pose)
        if not math.isfinite(policy.steering + policy.throttle):
            bad = True
        else:
            bad = self.departs(policy, expert) or self.would_hit(pose, policy)
        if not self.intervening:
            if bad:
                self.intervening, self._agreed_s = True, 0.0
                self.interventions += 1
        elif bad:
            self._agreed_s = 0.0
        else:
            self._agreed_s += self.dt
            if self._agreed_s >= self.s.hand_back_s - 1e-9:
                self.intervening = False
        return (expert, True) if self.intervening else (policy, False)
