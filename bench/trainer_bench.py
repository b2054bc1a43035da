"""Trainer benchmarks: the data pipeline against synthetic tensors already in memory, and
the policy runtime (JPEG to action) against the bare model forward."""

from __future__ import annotations

import dataclasses
import itertools
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from bench import Benchmark, Result, rate
from bench.storage_bench import frames as synthetic_frames
from bench.storage_bench import sim_jpegs
from sim.tasks import ENVIRONMENTS, TASKS
from storage.datadir import DataDir
from storage.schema import EpisodeMeta
from storage.training_view import Selection, training_view
from trainer.batches import BatchMaker
from trainer.config import make_config
from trainer.models import build_model
from trainer.runtime import PolicyRuntime, export_onnx, export_torchscript
from trainer.sampler import batches_for
from trainer.train import make_optimizer, train, train_step

STEPS = 60


def _data(tmp: Path, per_task: int = 600) -> DataDir:
    data = DataDir(tmp / "data", database=f"sqlite:///{tmp}/bench.db")
    jpegs = sim_jpegs(32)
    for i, task in enumerate(TASKS):
        meta = EpisodeMeta(data.new_episode_id(task), task, i, "expert", "sim", "floor3")
        rec = data.start_recording(meta, queue_frames=per_task + 1)
        for f in synthetic_frames(jpegs, per_task):
            rec.put(dataclasses.replace(f, task=task, task_index=i))
        data.finish_recording(rec, "success")
    return data


WARMUP = 5  # steps left out of every rate (thread pools, first allocations)
BLOCKS, BLOCK_STEPS = 8, 5


def _synthetic_batch(cfg):
    """Random tensors already in memory, laid out as the trainer's batches (channels last:
    a permuted uint8 NHWC gather)."""
    w, h = cfg.input_size
    b = cfg.batch_size
    return (torch.rand(b, h, w, 3).permute(0, 3, 1, 2), torch.arange(b) % len(TASKS),
            torch.randint(0, 2, (b,)), torch.rand(b, 2) * 2 - 1)


def _alternating_rates(view, cfg) -> tuple[float, float]:
    """Images/s of training steps on the real batches (the trainer's BatchMaker and
    sampler) and on synthetic tensors, in alternating blocks of a few steps of one model
    and optimizer: this VM's speed drifts by 10 % within a minute, and whole runs one
    after the other compare the drift more than the pipelines."""
    torch.manual_seed(0)
    net = build_model(cfg)
    opt = make_optimizer(net, cfg)
    make_batch = BatchMaker(view, cfg, torch.device("cpu"))
    sampler = batches_for(cfg.balanced_batches, view.task_index, view.train_indices,
                          cfg.batch_size, cfg.seed)
    order = itertools.chain.from_iterable(itertools.repeat(sampler))
    synthetic = _synthetic_batch(cfg)
    sides = {"real": lambda: make_batch(next(order)), "synthetic": lambda: synthetic}
    elapsed = dict.fromkeys(sides, 0.0)
    net.train()
    for block in range(BLOCKS + 1):
        for name in sorted(sides, reverse=block % 2 == 1):  # alternate which goes first
            t = time.perf_counter()
            for _ in range(WARMUP if block == 0 else BLOCK_STEPS):
                float(train_step(net, opt, cfg, *sides[name]()).detach())
            if block:  # block 0 is the warm-up
                elapsed[name] += time.perf_counter() - t
    n = BLOCKS * BLOCK_STEPS * cfg.batch_size
    return n / elapsed["real"], n / elapsed["synthetic"]


def _step_times(view, cfg, out: Path) -> tuple[float, float]:
    """Milliseconds a step of a real `train` run takes after WARMUP steps, with and
    without the making of its batch (from the run's step events)."""
    steps: dict[int, tuple[float, float]] = {}

    def on_event(ev):
        if ev["type"] == "step":
            elapsed = ev["step"] * cfg.batch_size / ev["images_per_s"]
            steps[ev["step"]] = (elapsed, elapsed * ev["data_share"])

    train(view, cfg, out, progress=False, max_steps=STEPS + WARMUP, on_event=on_event)
    (t0, d0), (t1, d1) = steps[WARMUP], steps[max(steps)]
    n = max(steps) - WARMUP
    return 1e3 * (t1 - t0) / n, 1e3 * ((t1 - t0) - (d1 - d0)) / n


def bench_training() -> list[Result]:
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        data = _data(Path(tmp))
        for variant in ("smil", "no_aug"):
            cfg = make_config(variant, "cpu-quick", epochs=10)  # enough epochs for STEPS
            view = training_view(data, Selection(), cfg.input_size, ENVIRONMENTS, 0.15, 0)
            real, synthetic = _alternating_rates(view, cfg)
            with_batch, step_only = _step_times(view, cfg, Path(tmp) / f"{variant}.ckpt")
            details = {"device": "cpu", "batch": cfg.batch_size, "input": list(cfg.input_size),
                       "steps": BLOCKS * BLOCK_STEPS, "block_steps": BLOCK_STEPS}
            out.append(Result(f"trainer.throughput cpu-quick ({variant})", real, synthetic,
                              "images/s", "the same model on synthetic tensors in memory, "
                              "alternating blocks", target=">= 0.9", details=details))
            out.append(Result(f"trainer.step cpu-quick ({variant}, a train run)", with_batch,
                              step_only, "ms", "the same run's steps without making batches",
                              higher_is_better=False, target=">= 0.9"))
    return out


def bench_runtime() -> list[Result]:
    """cpu-quick's compact net (a forward of well under a millisecond, so the JPEG decode
    weighs) and the paper preset's ResNet-18 at 224x224."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        data = _data(Path(tmp), per_task=64)
        jpeg = sim_jpegs(1)[0]  # a 320x240 camera frame as recorded
        for preset, extra in (("cpu-quick", {}), ("paper", {"pretrained": None, "batch_size": 8})):
            cfg = make_config("smil", preset, epochs=1, **extra)
            view = training_view(data, Selection(), cfg.input_size, ENVIRONMENTS, 0.15, 0)
            ckpt = train(view, cfg, Path(tmp) / f"{preset}.ckpt", progress=False,
                         max_steps=1).checkpoint
            files = {"torchscript": export_torchscript(ckpt, Path(tmp) / f"{preset}.pt"),
                     "onnx": export_onnx(ckpt, Path(tmp) / f"{preset}.onnx")}
            for backend in ("eager", "torchscript", "onnx"):
                rt = PolicyRuntime.load(ckpt, backend, files.get(backend))
                x = rt.preprocess(jpeg)[None]
                t = np.array([2])
                bare = rate(lambda rt=rt, x=x, t=t: rt.act_batch(x, t), min_time=1.0)
                full = rate(lambda rt=rt: rt.act("to_classroom", jpeg=jpeg), min_time=1.0)
                decode = rate(lambda rt=rt: rt.preprocess(jpeg), min_time=0.5)
                # ratio = bare / end to end, so "within 1.3 x the bare forward" is >= 1/1.3
                out.append(Result(f"trainer.runtime JPEG to action ({preset}, {backend})",
                                  1e3 / full, 1e3 / bare, "ms",
                                  f"bare {backend} forward on a ready tensor",
                                  higher_is_better=False, target=">= 0.77 (within 1.3 x)",
                                  details={"threads": torch.get_num_threads(),
                                           "input": list(cfg.input_size),
                                           "jpeg_decode_ms": round(1e3 / decode, 3)}))
    return out


BENCHMARKS = [Benchmark("trainer.throughput", bench_training),
              Benchmark("trainer.runtime", bench_runtime)]
