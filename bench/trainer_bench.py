"""Trainer benchmarks: the data pipeline against synthetic tensors already in memory, and
the policy runtime (JPEG to action) against the bare model forward."""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from bench import Benchmark, Result, rate
from bench.storage_bench import frames as synthetic_frames
from bench.storage_bench import sim_jpegs
from sim.tasks import ENVIRONMENTS, TASKS
from storage.datadir import DataDir
from storage.schema import EpisodeMeta
from storage.training_view import Selection, training_view
from trainer.config import make_config
from trainer.models import build_model
from trainer.runtime import PolicyRuntime, export_onnx, export_torchscript
from trainer.train import make_optimizer, train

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


def _synthetic_rate(cfg, steps: int = STEPS) -> float:
    """Images/s of the same model and optimizer on random tensors already in memory."""
    torch.manual_seed(0)
    net = build_model(cfg)
    opt = make_optimizer(net, cfg)
    w, h = cfg.input_size
    x = torch.rand(cfg.batch_size, 3, h, w)
    task = torch.arange(cfg.batch_size) % len(TASKS)
    act = torch.rand(cfg.batch_size, 2) * 2 - 1
    env = torch.randint(0, 2, (cfg.batch_size,))
    net.train()
    for i in range(steps + 5):
        if i == 5:
            t = time.perf_counter()
        pred, logits = net(x, task)
        loss = F.mse_loss(pred, act) + cfg.env_loss_weight * F.cross_entropy(logits, env)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return steps * cfg.batch_size / (time.perf_counter() - t)


WARMUP = 5  # steps left out of both rates (thread pools, first allocations)


def _real_rate(view, cfg, out: Path) -> float:
    """Images/s of the real pipeline over steps WARMUP..STEPS, from the trainer's events
    (cumulative images and rate per step), so both sides skip the same warm-up."""
    steps: dict[int, tuple[int, float]] = {}

    def on_event(ev):
        if ev["type"] == "step":
            seen = ev["step"] * cfg.batch_size
            steps[ev["step"]] = (seen, seen / ev["images_per_s"])

    train(view, cfg, out, progress=False, max_steps=STEPS + WARMUP, on_event=on_event)
    (s0, t0), (s1, t1) = steps[WARMUP], steps[max(steps)]
    return (s1 - s0) / (t1 - t0)


def bench_training() -> list[Result]:
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        data = _data(Path(tmp))
        for variant in ("smil", "no_aug"):
            cfg = make_config(variant, "cpu-quick", epochs=10)  # enough epochs for STEPS
            view = training_view(data, Selection(), cfg.input_size, ENVIRONMENTS, 0.15, 0)
            # interleaved twice, best of each: this VM's speed drifts within a run
            real, synthetic = [], []
            for _ in range(2):
                real.append(_real_rate(view, cfg, Path(tmp) / f"{variant}.ckpt"))
                synthetic.append(_synthetic_rate(cfg))
            out.append(Result(f"trainer.throughput cpu-quick ({variant})", max(real),
                              max(synthetic), "images/s",
                              "the same model on synthetic tensors in memory", target=">= 0.9",
                              details={"device": "cpu", "batch": cfg.batch_size,
                                       "input": list(cfg.input_size),
                                       "real": [round(r) for r in real],
                                       "synthetic": [round(r) for r in synthetic]}))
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
                out.append(Result(f"trainer.runtime JPEG to action ({preset}, {backend})",
                                  1e3 / full, 1e3 / bare, "ms",
                                  f"bare {backend} forward on a ready tensor",
                                  higher_is_better=False, target="<= 1.3 x",
                                  details={"threads": torch.get_num_threads(),
                                           "input": list(cfg.input_size)}))
    return out


BENCHMARKS = [Benchmark("trainer.throughput", bench_training),
              Benchmark("trainer.runtime", bench_runtime)]
