"""Training over several processes: `smil train --nproc N [--nnodes M --rdzv-endpoint H:P]`
runs itself again under PyTorch's torchrun, and each process trains one share of every
batch with DistributedDataParallel.

How the paper's batches survive the split: every rank draws the same global batch (the
same sampler, the same seed), so the exact B/4-per-task balance holds for the global batch,
and takes every world-th frame of it: equal shares, so the mean of the ranks' mean losses
is the global batch's mean loss. BatchNorm normalises with the whole global batch's
statistics (`GlobalBatchNorm2d`, gloo and NCCL alike; PyTorch's SyncBatchNorm is GPU-only),
so N processes compute what one process computes on the global batch: the same weights,
within floating point (tests/trainer/test_distributed.py). Only rank 0 writes events,
validates and saves; the checkpoint is a one-process run's format.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import torch
import torch.distributed as dist
from torch import nn

from errors import SmilError


class DistributedError(SmilError, ValueError):
    """A split that cannot be: a batch that does not divide over the processes."""


@dataclass(frozen=True)
class Ranks:
    rank: int
    world: int
    local_rank: int

    @property
    def main(self) -> bool:
        return self.rank == 0


def from_env() -> Ranks | None:
    """This process's place when torchrun started it (WORLD_SIZE > 1); None otherwise."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return None
    return Ranks(int(os.environ["RANK"]), world, int(os.environ.get("LOCAL_RANK", "0")))


def init(ranks: Ranks, device: str | None = None) -> torch.device:
    """Join the process group (NCCL on GPUs, gloo on CPUs); this rank's device."""
    use_cuda = torch.cuda.is_available() and (device is None or device.startswith("cuda"))
    dev = torch.device(f"cuda:{ranks.local_rank}") if use_cuda else torch.device("cpu")
    if use_cuda:
        torch.cuda.set_device(dev)
    if not dist.is_initialized():
        dist.init_process_group("nccl" if use_cuda else "gloo")
    return dev


def barrier() -> None:
    if dist.is_initialized():
        dist.barrier()


def shard(batch: np.ndarray, ranks: Ranks | None) -> np.ndarray:
    """This rank's share of a global batch: every world-th frame, from its rank on."""
    return batch if ranks is None else batch[ranks.rank::ranks.world]


def check_batch(batch_size: int, ranks: Ranks | None) -> None:
    if ranks is not None and batch_size % ranks.world:
        raise DistributedError(f"a batch of {batch_size} does not split evenly over {ranks.world} "
                               f"processes: choose --batch-size as a multiple of {ranks.world}")


class GlobalBatchNorm2d(nn.BatchNorm2d):
    """BatchNorm2d over the global batch: the per-channel sums are all-reduced with autograd
    (torch.distributed.nn), so forward and gradients are those of one process holding every
    rank's frames. The same parameters and buffers as BatchNorm2d: checkpoints do not change."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training:
            return super().forward(x)
        from torch.distributed.nn.functional import all_reduce

        n_local = x.numel() // x.shape[1]
        dims = (0, 2, 3)
        stats = torch.cat([x.sum(dims), (x * x).sum(dims),
                           torch.full((1,), float(n_local), device=x.device, dtype=x.dtype)])
        stats = all_reduce(stats)
        c = x.shape[1]
        n = stats[-1]
        mean = stats[:c] / n
        var = stats[c:2 * c] / n - mean * mean  # biased: what normalisation uses
        with torch.no_grad():
            m = self.momentum
            self.running_mean.mul_(1 - m).add_(m * mean.detach())
            self.running_var.mul_(1 - m).add_(m * var.detach() * n / (n - 1))
            self.num_batches_tracked.add_(1)
        shape = (1, c, 1, 1)
        y = (x - mean.view(shape)) / torch.sqrt(var.view(shape) + self.eps)
        return y * self.weight.view(shape) + self.bias.view(shape)


def global_batchnorm(module: nn.Module) -> nn.Module:
    """Every BatchNorm2d in `module` as a GlobalBatchNorm2d with the same state."""
    for name, child in module.named_children():
        if type(child) is nn.BatchNorm2d:
            g = GlobalBatchNorm2d(child.num_features, child.eps, child.momentum, child.affine,
                                  child.track_running_stats).to(child.weight.device)
            g.load_state_dict(child.state_dict())
            setattr(module, name, g)
        else:
            global_batchnorm(child)
    return module


def wrap(net: nn.Module, dev: torch.device) -> nn.Module:
    from torch.nn.parallel import DistributedDataParallel

    net = global_batchnorm(net)
    # unused parameters: the sub-policy of a task the selection has no frames of
    return DistributedDataParallel(net, device_ids=[dev.index] if dev.type == "cuda" else None,
                                   find_unused_parameters=True)


def launch(argv: list[str], nproc: int, nnodes: int = 1, rdzv_endpoint: str | None = None) -> int:
    """Run `smil <argv>` under torchrun, N processes per node; its exit status."""
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", str(nproc),
           "--nnodes", str(nnodes)]
    if rdzv_endpoint:
        cmd += ["--rdzv-backend", "c10d", "--rdzv-endpoint", rdzv_endpoint]
    else:
        cmd += ["--standalone"]
    # each process gets its share of the cores (torchrun would give every one a single thread)
    threads = max(1, (os.cpu_count() or 1) // nproc)
    env = os.environ | {"OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", str(threads))}
    return subprocess.call(cmd + ["-m", "app.cli", *without_launch_flags(argv)], env=env)


LAUNCH_FLAGS = ("--nproc", "--nnodes", "--rdzv-endpoint")


def without_launch_flags(argv: list[str]) -> list[str]:
    """The command line each process runs: the launcher's own flags left out (torchrun
    would read them as abbreviations of its own)."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a in LAUNCH_FLAGS:
            skip = True
        elif not a.startswith(tuple(f + "=" for f in LAUNCH_FLAGS)):
            out.append(a)
    return out

