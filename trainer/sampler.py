"""Batches that hold every task trained on in equal shares (B/4 each when all four are),
or plain shuffled ones; either may draw turning frames more often than they occur
(`steering_weights`)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from sim.tasks import TASKS
from storage.training_view import SelectionError

STEER_BINS = np.array([0.025, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4])  # edges of |steering| bins


def steering_weights(steering: np.ndarray, task_index: np.ndarray, indices: np.ndarray,
                     strength: float, cap: float = 25.0) -> np.ndarray | None:
    """Per-index sampling weights that raise turns against straight driving: within each
    task, a frame's weight is its |steering| bin's frequency to the power -strength (0: as
    recorded; 1: every bin drawn as often), at most `cap` times the task's commonest bin's.

    Why: the expert turns hard for a second or two per episode (into a door, out of a
    corner, round a desk) and drives straight the rest; in the simulator's demonstrations
    |steering| > 0.2 is 1 to 2 % of the goal tasks' frames, so a network fitted by MSE on
    frames as recorded learns to go straight past every door. None when strength is 0."""
    if strength <= 0:
        return None
    w = np.ones(len(indices))
    bins = np.digitize(np.abs(steering[indices]), STEER_BINS)
    tasks = task_index[indices]
    for t in np.unique(tasks):
        mine = tasks == t
        freq = np.bincount(bins[mine], minlength=len(STEER_BINS) + 1) / mine.sum()
        per_bin = np.where(freq > 0, np.maximum(freq, 1e-12) ** -strength, 0.0)
        per_bin = np.minimum(per_bin, cap * per_bin[freq > 0].min())
        w[mine] = per_bin[bins[mine]]
    return w


def correction_weights(weights: np.ndarray | None, correction: np.ndarray, indices: np.ndarray,
                       weight: float) -> np.ndarray | None:
    """`weights` (None: all equal) with the person's corrections drawn `weight` times as
    often; unchanged when there are none or the weight is 1."""
    mine = correction[indices]
    if weight == 1.0 or not mine.any():
        return weights
    out = np.ones(len(indices)) if weights is None else weights.copy()
    out[mine] *= weight
    return out


class BalancedBatches:
    """Each batch: equal shares of each task that has frames (batch_size/4 each when all
    four have; the remainder of an uneven split goes to the first tasks), drawn without
    replacement from each task's pool and reshuffled when a pool runs out. An epoch is
    len(indices)/batch_size batches, so the small tasks are seen more often than the large
    ones, never less. A task without frames is not trained on (the checkpoint says so)."""

    def __init__(self, task_index: np.ndarray, indices: np.ndarray, batch_size: int, seed: int = 0,
                 weights: np.ndarray | None = None):
        masks = [task_index[indices] == t for t in range(len(TASKS))]
        present = [t for t, m in enumerate(masks) if m.any()]
        if not present:
            raise SelectionError("no frames to train on: record or select episodes of a task")
        if batch_size < len(present):
            raise ValueError(f"batch size {batch_size} is smaller than the {len(present)} tasks")
        self.tasks = [TASKS[t] for t in present]  # in task order
        self.shares = [len(a) for a in np.array_split(np.arange(batch_size), len(present))]
        masks = [masks[t] for t in present]
        self.pools = [indices[m] for m in masks]
        self.batches = max(1, len(indices) // batch_size)
        self.rng = np.random.default_rng(seed)
        self._orders = [self.rng.permutation(p) for p in self.pools]
        self._pos = [0] * len(present)
        self._p = None  # weighted: each task's draw probabilities, with replacement
        if weights is not None:
            self._p = [weights[m] / weights[m].sum() for m in masks]

    def __len__(self) -> int:
        return self.batches

    def _take(self, t: int) -> np.ndarray:
        if self._p is not None:
            return self.rng.choice(self.pools[t], self.shares[t], p=self._p[t])
        out = []
        need = self.shares[t]
        while need:
            order, pos = self._orders[t], self._pos[t]
            k = min(need, len(order) - pos)
            out.append(order[pos:pos + k])
            self._pos[t] += k
            need -= k
            if self._pos[t] == len(order):
                self._orders[t], self._pos[t] = self.rng.permutation(self.pools[t]), 0
        return np.concatenate(out)

    def __iter__(self) -> Iterator[np.ndarray]:
        for _ in range(self.batches):
            yield np.concatenate([self._take(t) for t in range(len(self.pools))])


class ShuffledBatches:
    """The plain network's batches: all data, shuffled, unbalanced."""

    def __init__(self, indices: np.ndarray, batch_size: int, seed: int = 0,
                 weights: np.ndarray | None = None):
        self.indices, self.batch_size = indices, batch_size
        self.rng = np.random.default_rng(seed)
        self._p = None if weights is None else weights / weights.sum()

    def __len__(self) -> int:
        return max(1, len(self.indices) // self.batch_size)

    def __iter__(self) -> Iterator[np.ndarray]:
        if self._p is not None:
            for _ in range(len(self)):
                yield self.rng.choice(self.indices, self.batch_size, p=self._p)
            return
        order = self.rng.permutation(self.indices)
        for i in range(len(self)):
            yield order[i * self.batch_size:(i + 1) * self.batch_size]


def batches_for(balanced: bool, task_index: np.ndarray, indices: np.ndarray, batch_size: int,
                seed: int = 0, weights: np.ndarray | None = None
                ) -> BalancedBatches | ShuffledBatches:
    """The sampler a config asks for: balanced by task (smil, multihead) or shuffled (plain),
    drawing by `weights` (one per index) when given."""
    if balanced:
        return BalancedBatches(task_index, indices, batch_size, seed, weights)
    return ShuffledBatches(indices, batch_size, seed, weights)
