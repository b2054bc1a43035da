"""Training over two processes (gloo on the CPU) computes what one process computes on the
same global batches: the same weights after a few steps, within floating point; and
`smil train --nproc 2` runs torchrun and writes a one-process checkpoint's format."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import torch.multiprocessing as mp
from safetensors.torch import load_file

from storage.datadir import DataDir
from tests.ports import free_port
from tests.trainer.conftest import tiny_config, view_of
from trainer.checkpoint import load_checkpoint
from trainer.distributed import Ranks, shard
from trainer.train import train

STEPS = 3
# No random augmentation or dropout: each process would draw its own, where one process
# draws one set for the whole batch (the split itself is what is compared). SGD: AdamW
# divides by the root of the squared gradients, so where a gradient is zero in one sum
# and 1e-12 in the other (a unit that ReLU switched off) its step differs by up to the
# learning rate; a handful of weights out of 10^5 do, on either side of the split.
EXACT = dict(augment=False, dropout=0.0, batch_size=16, epochs=2, optimizer="sgd", lr=0.05)


@pytest.fixture(scope="module")
def data_root(tiny_data):
    return tiny_data.root


def _view(root):
    return view_of(DataDir(root))


def _rank(rank: int, world: int, port: int, root, out) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank),
                      WORLD_SIZE=str(world), LOCAL_RANK=str(rank))
    import torch

    torch.set_num_threads(1)
    train(_view(root), tiny_config(**EXACT), out, device="cpu", progress=False, max_steps=STEPS,
          ranks=Ranks(rank, world, rank))


def test_two_processes_give_the_weights_of_one_on_the_same_global_batches(data_root, tmp_path):
    import torch

    torch.set_num_threads(1)
    one = train(_view(data_root), tiny_config(**EXACT), tmp_path / "one.safetensors", device="cpu",
                progress=False, max_steps=STEPS)
    mp.start_processes(_rank, args=(2, free_port(), data_root, tmp_path / "two.safetensors"),
                       nprocs=2, join=True, start_method="spawn")
    a, b = load_file(str(one.checkpoint)), load_file(str(tmp_path / "two.safetensors"))
    assert a.keys() == b.keys()  # the same format: BatchNorm's state included
    moved = 0
    for k in a:
        assert torch.allclose(a[k].float(), b[k].float(), rtol=1e-4, atol=1e-5), k
        moved += int(k.endswith("running_mean") and bool(a[k].abs().sum() > 0))
    assert moved > 0  # the batch statistics were those of the global batch on both sides
    two = load_checkpoint(tmp_path / "two.safetensors")
    assert two.metrics["processes"] == 2 and two.metrics["steps"] == STEPS


def test_each_rank_takes_an_equal_share_and_the_global_batch_keeps_its_balance():
    batch = np.arange(16)  # 4 tasks x 4: positions 0-3 task 0, 4-7 task 1, ...
    parts = [shard(batch, Ranks(r, 2, r)) for r in range(2)]
    assert [len(p) for p in parts] == [8, 8] and sorted(np.concatenate(parts)) == list(batch)
    for p in parts:  # each share holds every task equally too
        assert np.bincount(p // 4).tolist() == [2, 2, 2, 2]


def test_smil_train_nproc_runs_torchrun_and_writes_a_loadable_checkpoint(data_root, tmp_path):
    out = tmp_path / "ddp.safetensors"
    cmd = [sys.executable, "-m", "app.cli", "train", "--data", str(data_root), "--batch-size", "16",
           "--max-steps", "2", "--device", "cpu", "--nproc", "2", "--events", str(tmp_path / "ev.jsonl"),
           "--out", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                       env=os.environ | {"OMP_NUM_THREADS": "1"})
    assert r.returncode == 0, r.stderr[-3000:]
    ckpt = load_checkpoint(out)
    assert ckpt.metrics["processes"] == 2
    events = (tmp_path / "ev.jsonl").read_text().splitlines()
    assert sum('"type": "done"' in e for e in events) == 1  # rank 0 alone reports

def test_a_batch_that_does_not_split_over_the_processes_is_refused(data_root, tmp_path, capsys):
    from app.cli import main

    code = main(["train", "--data", str(data_root), "--batch-size", "16", "--nproc", "3",
                 "--out", str(tmp_path / "x.safetensors")])
    assert code == 2 and "16 does not split evenly over 3" in capsys.readouterr().err
    assert not (tmp_path / "x.safetensors").exists()
