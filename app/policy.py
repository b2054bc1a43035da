"""A deployed policy as the control loop's command source, and the slot that holds it.

Loading a checkpoint (torch, weights, a warm-up inference) happens in the caller's thread;
the loop only ever sees a finished `PolicySource`, swapped in by one assignment under its
lock. The previous policy stays loaded, so a rollback is one swap too.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.status import PolicyStatus
from sim.actions import Action


@dataclass(frozen=True)
class Observation:
    """What a command source sees each cycle."""

    pose: tuple[float, float, float]
    jpeg: bytes  # the frame as recorded: a policy preprocesses exactly as in training
    task: str


class PolicySource:
    """Drives with a trained policy; the task buttons pick its sub-policy."""

    def __init__(self, runtime, checkpoint_id: str):
        self.runtime = runtime
        self.checkpoint_id = checkpoint_id
        self.inference_ms = 0.0

    @classmethod
    def load(cls, path: Path, checkpoint_id: str) -> PolicySource:
        from trainer.runtime import PolicyRuntime

        source = cls(PolicyRuntime.load(path), checkpoint_id)
        w, h = source.runtime.width, source.runtime.height
        source.runtime.act_batch(np.zeros((1, h, w, 3), np.uint8), np.zeros(1, np.int64))  # warm up
        return source

    @property
    def tasks(self) -> list[str]:
        """The tasks it was trained on: the only ones it may drive."""
        return self.runtime.ckpt.trained_tasks

    def decide(self, obs: Observation) -> Action:
        t = time.perf_counter()
        action = self.runtime.act(obs.task, jpeg=obs.jpeg)
        self.inference_ms = 1e3 * (time.perf_counter() - t)
        return action

    def describe(self, previous_id: str | None = None) -> PolicyStatus:
        cfg = self.runtime.ckpt.config
        return PolicyStatus(checkpoint_id=self.checkpoint_id, variant=cfg.variant,
                            preset=cfg.preset, input_size=list(cfg.input_size),
                            inference_ms=round(self.inference_ms, 2), previous_id=previous_id,
                            tasks=list(self.tasks))


class PolicySlot:
    """The deployed policy and the one before it."""

    def __init__(self):
        self._lock = threading.Lock()
        self.current: PolicySource | None = None
        self.previous: PolicySource | None = None

    def put(self, source: PolicySource) -> None:
        with self._lock:
            self.previous, self.current = self.current, source

    def rollback(self) -> PolicySource:
        with self._lock:
            if self.previous is None:
                raise LookupError("no previous policy to roll back to")
            self.previous, self.current = self.current, self.previous
            return self.current

    def describe(self) -> PolicyStatus | None:
        cur, prev = self.current, self.previous
        if cur is None:
            return None
        return cur.describe(prev.checkpoint_id if prev else None)
