"""Training over processes (`smil train --nproc`): images per second with 2 processes
against 1, the same data, batch and steps, each run a real `smil train` command. On a
2-core CPU the two processes share the cores one process already used, so the ratio shows
what the split costs (its all-reduces); on a machine with a GPU per process it shows what
it gains."""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import torch

from bench import Benchmark, Result
from bench.trainer_bench import _data
from trainer.checkpoint import load_checkpoint

STEPS = 60


def _images_per_s(data_root: Path, out: Path, nproc: int) -> float:
    cmd = [sys.executable, "-m", "app.cli", "train", "--data", str(data_root), "--epochs", "10",
           "--max-steps", str(STEPS), "--nproc", str(nproc), "--out", str(out)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=1800)
    return float(load_checkpoint(out).metrics["images_per_s"])


def bench_ddp() -> list[Result]:
    with tempfile.TemporaryDirectory() as tmp:
        data = _data(Path(tmp))
        one = _images_per_s(data.root, Path(tmp) / "one.safetensors", 1)
        two = _images_per_s(data.root, Path(tmp) / "two.safetensors", 2)
    device = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "cpu"
    return [Result("trainer.ddp cpu-quick, 2 processes", two, one, "images/s",
                   "one process, the same batches", details={"steps": STEPS, "device": device})]


BENCHMARKS = [Benchmark("trainer.ddp", bench_ddp)]
