"""bf16 mixed precision against fp32 on this CPU (trainer/precision.py): a cpu-quick
training step, the batched forward of an evaluation's 200 robots, and the whole control
step of those robots, each timed in alternating blocks of both precisions, the ratio
bf16 over fp32. Where the CPU has no native bf16 (`native_bf16` in the details), oneDNN
emulates it and the ratio is under 1."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from bench import Benchmark, Result
from bench.eval_bench import ROBOTS, _rates
from bench.trainer_bench import _data, _synthetic_batch
from sim.env import as_world
from sim.mapfile import load_map
from sim.tasks import ENVIRONMENTS
from storage.training_view import Selection, training_view
from trainer.config import make_config
from trainer.models import build_model
from trainer.precision import cpu_has_native_bf16
from trainer.runtime import PolicyRuntime
from trainer.train import make_optimizer, train, train_step

BLOCKS, BLOCK_STEPS = 6, 5


def bench_precision() -> list[Result]:
    details = {"native_bf16": cpu_has_native_bf16(), "threads": torch.get_num_threads()}
    fp32, bf16 = _train_step_rates()
    out = [Result("trainer.precision train step cpu-quick (smil), bf16", bf16, fp32, "images/s",
                  "the same model and batch in fp32, alternating blocks", details=details)]
    with tempfile.TemporaryDirectory() as tmp:
        data = _data(Path(tmp), per_task=64)
        cfg = make_config("smil", "cpu-quick", epochs=1)
        view = training_view(data, Selection(), cfg.input_size, ENVIRONMENTS, 0.15, 0)
        ckpt = train(view, cfg, Path(tmp) / "p.ckpt", progress=False, max_steps=1).checkpoint
        runtimes = {p: PolicyRuntime.load(ckpt, precision=p) for p in ("fp32", "bf16")}
        world = as_world(load_map("floor1"))
        steps: dict[str, list[float]] = {"fp32": [], "bf16": []}
        forwards: dict[str, list[float]] = {"fp32": [], "bf16": []}
        for _ in range(2):  # interleaved: this VM's speed drifts within a minute
            for p, rt in runtimes.items():
                step_s, forward_s = _rates(rt, world, (160, 120), False)
                steps[p].append(step_s)
                forwards[p].append(forward_s)
    med = {k: {p: float(np.median(v)) for p, v in d.items()} for k, d in
           (("step", steps), ("forward", forwards))}
    out.append(Result(f"trainer.precision batched forward of {ROBOTS} robots, bf16",
                      ROBOTS / med["forward"]["bf16"], ROBOTS / med["forward"]["fp32"],
                      "robot-steps/s", "the same forward in fp32", details=details))
    out.append(Result(f"trainer.precision eval step of {ROBOTS} robots (camera 160x120), bf16",
                      ROBOTS / med["step"]["bf16"], ROBOTS / med["step"]["fp32"],
                      "robot-steps/s", "the same control step in fp32",
                      details=details | {"bf16_step_over_its_forward": round(
                          med["forward"]["bf16"] / med["step"]["bf16"], 3)}))
    return out


def _train_step_rates() -> tuple[float, float]:
    """Images/s of cpu-quick smil training steps (forward, backward, AdamW) on one synthetic
    batch, fp32 and bf16 in alternating blocks of one model and optimizer."""
    configs = {p: make_config("smil", "cpu-quick", cpu_precision=p) for p in ("fp32", "bf16")}
    torch.manual_seed(0)
    net = build_model(configs["fp32"]).train()
    opt = make_optimizer(net, configs["fp32"])
    x, task, env, actions = _synthetic_batch(configs["fp32"])
    x = x.contiguous()

    def block(precision: str) -> float:
        start = time.perf_counter()
        for _ in range(BLOCK_STEPS):
            train_step(net, opt, configs[precision], x, task, env, actions)
        return BLOCK_STEPS * configs[precision].batch_size / (time.perf_counter() - start)

    block("fp32"), block("bf16")  # warm-up: thread pools, oneDNN's kernels
    rates = {"fp32": [], "bf16": []}
    for _ in range(BLOCKS):
        for p in rates:
            rates[p].append(block(p))
    return float(np.median(rates["fp32"])), float(np.median(rates["bf16"]))


BENCHMARKS = [Benchmark("trainer.precision", bench_precision)]
