"""Batches that hold every task in exactly equal shares (B/4 each), or plain shuffled ones."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from sim.tasks import TASKS


class BalancedBatches:
    """Each batch: batch_size/4 samples of each task, drawn without replacement from each
    task's pool and reshuffled when a pool runs out. An epoch is len(indices)/batch_size
    batches, so the small tasks are seen more often than the large ones, never less."""

    def __init__(self, task_index: np.ndarray, indices: np.ndarray, batch_size: int, seed: int = 0):
        n_tasks = len(TASKS)
        if batch_size % n_tasks:
            raise ValueError(f"batch size {batch_size} is not divisible by {n_tasks}")
        self.per_task = batch_size // n_tasks
        self.pools = [indices[task_index[indices] == t] for t in range(n_tasks)]
        empty = [TASKS[t] for t, p in enumerate(self.pools) if len(p) == 0]
        if empty:
            raise ValueError(f"balanced batches need every task; no frames of {', '.join(empty)}")
        self.batches = max(1, len(indices) // batch_size)
        self.rng = np.random.default_rng(seed)
        self._orders = [self.rng.permutation(p) for p in self.pools]
        self._pos = [0] * n_tasks

    def __len__(self) -> int:
        return self.batches

    def _take(self, t: int) -> np.ndarray:
        out = []
        need = self.per_task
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

    def __init__(self, indices: np.ndarray, batch_size: int, seed: int = 0):
        self.indices, self.batch_size = indices, batch_size
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return max(1, len(self.indices) // self.batch_size)

    def __iter__(self) -> Iterator[np.ndarray]:
        order = self.rng.permutation(self.indices)
        for i in range(len(self)):
            yield order[i * self.batch_size:(i + 1) * self.batch_size]


def batches_for(balanced: bool, task_index: np.ndarray, indices: np.ndarray, batch_size: int,
                seed: int = 0) -> BalancedBatches | ShuffledBatches:
    """The sampler a config asks for: balanced by task (smil, multihead) or shuffled (plain)."""
    if balanced:
        return BalancedBatches(task_index, indices, batch_size, seed)
    return ShuffledBatches(indices, batch_size, seed)
