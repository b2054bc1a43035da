"""Shared autonomy: in autonomous mode the person takes over from the policy by moving the
stick past a deadzone, and hands back by letting go for a hold time.

The control loop asks `decide` once a cycle with the driver's command (as `Teleop.current`
gives it: a stop once the deadman has expired) and the policy's. Input past the deadzone
takes over from that cycle on; the policy drives again only after the driver has sent
released input (inside the deadzone) for `hold_s` without a break. A deadman expiry
during a takeover is not a release: the person's command is then a stop, and the robot
holds still until the driver is back and lets go on purpose.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from sim.actions import Action

TAKEOVER_DEADZONE = 0.1  # of full scale, on either axis
DEFAULT_HOLD_S = 0.5
MAX_HOLD_S = 10.0

Driver = Literal["policy", "person"]


@dataclass(frozen=True)
class Decision:
    driver: Driver  # who drives this cycle
    label: Action  # the command this cycle obeys: the person's or the policy's
    started: bool  # an intervention began this cycle


class Takeover:
    """Who drives in autonomous mode, cycle by cycle; counts the interventions."""

    def __init__(self, clock: Callable[[], float], hold_s: float = DEFAULT_HOLD_S,
                 deadzone: float = TAKEOVER_DEADZONE):
        self._clock = clock  # the teleop's clock, so the hold and the deadman agree
        self.hold_s = hold_s
        self.deadzone = deadzone
        self.driver: Driver = "policy"
        self.interventions = 0
        self._released_since: float | None = None

    def reset(self) -> None:
        """The policy drives; the count starts again (a new episode, autonomous mode again)."""
        self.driver, self.interventions, self._released_since = "policy", 0, None

    def new_episode(self) -> None:
        """The count is per episode; who drives does not change."""
        self.interventions = 0

    def pressed(self, person: Action) -> bool:
        return max(abs(person.steering), abs(person.throttle)) > self.deadzone

    def decide(self, person: Action, alive: bool, policy: Action) -> Decision:
        now = self._clock()
        if alive and self.pressed(person):
            started = self.driver == "policy"
            if started:
                self.interventions += 1
            self.driver, self._released_since = "person", None
            return Decision("person", person, started)
        if self.driver == "person":
            if not alive:  # the deadman expired: a stop, and not a release
                self._released_since = None
                return Decision("person", person, False)
            if self._released_since is None:
                self._released_since = now
            if now - self._released_since < self.hold_s - 1e-9:  # (a clock's sum of periods)
                return Decision("person", person, False)
            self.driver, self._released_since = "policy", None
        return Decision("policy", policy, False)

