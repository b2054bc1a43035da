"""Training on a storage training view: balanced batches, augmentation, the schedule,
progress on the terminal and as events, a checkpoint at the end."""

from __future__ import annotations

import json
import logging
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn
from tqdm import tqdm

from sim.tasks import TASKS
from storage.training_view import SelectionError, TrainingView
from trainer import distributed
from trainer.augment import to_input
from trainer.batches import BatchMaker, Images, model_layout
from trainer.checkpoint import save_checkpoint
from trainer.config import ConfigError, TrainConfig
from trainer.models import SmilNet, build_model
from trainer.precision import cpu_autocast
from trainer.sampler import batches_for, correction_weights, steering_weights

log = logging.getLogger(__name__)
EVENT_EVERY = 20  # steps


@dataclass
class TrainResult:
    checkpoint: Path | None  # None: not saved (an ensemble's member)
    metrics: dict
    model: SmilNet


class Cancelled(Exception):
    pass


class EventSink:
    """Where a training's JSON events go: a callback, a JSON-lines file (appended), both
    or neither. The file is opened for each event (a few a second at most), so nothing is
    left open when a training fails or is cancelled."""

    def __init__(self, on_event: Callable[[dict], None] | None = None, path: Path | None = None):
        self.on_event = on_event
        self.path = path

    def __call__(self, ev: dict) -> None:
        if self.on_event:
            self.on_event(ev)
        if self.path:
            with open(self.path, "a") as f:
                f.write(json.dumps(ev) + "\n")


def pick_device(name: str | None = None) -> torch.device:
    if name:
        return torch.device(name)
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def make_optimizer(net: SmilNet, c: TrainConfig) -> torch.optim.Optimizer:
    if c.optimizer == "sgd":
        return torch.optim.SGD(net.parameters(), lr=c.lr, momentum=c.momentum,
                               weight_decay=c.weight_decay)
    if c.optimizer == "adamw":
        return torch.optim.AdamW(net.parameters(), lr=c.lr, weight_decay=c.weight_decay)
    raise ConfigError(f"unknown optimizer {c.optimizer!r}")


def make_schedule(opt: torch.optim.Optimizer, c: TrainConfig):
    """Divide the rate by 1/gamma every lr_step_epochs epochs (stepped once per epoch)."""
    return torch.optim.lr_scheduler.StepLR(opt, step_size=c.lr_step_epochs, gamma=c.lr_gamma)


def losses(net: SmilNet, c: TrainConfig, x, task, actions, env):
    pred, env_logits = net(x, task)
    squared = (pred.float() - actions) ** 2
    action_loss = squared.mean()  # the plain MSE: what is reported, comparable with the mean's
    loss = action_loss
    if c.steer_weight != 1.0:  # the steering's error counted steer_weight times the throttle's
        loss = (squared[:, 0] * c.steer_weight + squared[:, 1]).mean() / 2
    if env_logits is not None and c.env_loss_weight > 0:
        loss = loss + c.env_loss_weight * F.cross_entropy(env_logits.float(), env)
    return loss, action_loss, pred, env_logits


def train_step(net: SmilNet, opt: torch.optim.Optimizer, c: TrainConfig, x, task, env,
               actions) -> torch.Tensor:
    """One optimizer step on a batch; returns its action loss (not synchronised)."""
    with _autocast(c, x.device):
        loss, action_loss, _, _ = losses(net, c, x, task, actions, env)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    return action_loss


@torch.no_grad()
def validate(net: SmilNet, c: TrainConfig, images: Images, view: TrainingView, idx: np.ndarray,
             device, batch: int = 512) -> dict:
    net.eval()
    se, n, correct = 0.0, 0, 0
    for i in range(0, len(idx), batch):
        b = idx[i:i + batch]
        x = model_layout(to_input(images.batch(b)), c)
        task = torch.from_numpy(view.task_index[b]).to(device)
        with _autocast(c, device):
            pred, env_logits = net(x, task)
        target = torch.from_numpy(view.actions[b]).to(device)
        se += float(((pred.float() - target) ** 2).mean(dim=1).sum())
        n += len(b)
        if env_logits is not None:
            env = torch.from_numpy(view.environment_index[b]).to(device)
            correct += int((env_logits.argmax(dim=1) == env).sum())
    net.train()
    return {"val_loss": se / max(n, 1), "env_accuracy": correct / max(n, 1) if net.env_head else None}


def _autocast(c: TrainConfig, device):
    if device.type == "cpu":
        return cpu_autocast(c.cpu_precision, device)
    enabled = c.amp and device.type == "cuda"
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=enabled)


def train(view: TrainingView, config: TrainConfig, out: Path | str | None, device: str | None = None,
          on_event: Callable[[dict], None] | None = None, events_path: Path | None = None,
          stop: threading.Event | None = None, progress: bool = True,
          max_steps: int | None = None, ranks: distributed.Ranks | None = None) -> TrainResult:
    """Train `config` on the view's train split and save the checkpoint to `out` (None: keep
    the trained network in the result only, as an ensemble does its members'). With
    `ranks` (torchrun's processes), this process trains its share of every global batch
    (trainer/distributed.py); only rank 0 reports, validates and saves."""
    dev = distributed.init(ranks, device) if ranks else pick_device(device)
    distributed.check_batch(config.batch_size, ranks)
    if ranks and not ranks.main:
        on_event, events_path, progress = None, None, False
    torch.manual_seed(config.seed)
    c = config
    train_idx, val_idx = view.train_indices, view.val_indices
    if len(train_idx) == 0:
        raise SelectionError("the training split is empty: record more episodes")
    trained_tasks = [TASKS[t] for t in np.unique(view.task_index[train_idx])]  # what it can drive
    net = build_model(c).to(dev)
    if c.channels_last and dev.type == "cuda":
        net = net.to(memory_format=torch.channels_last)
    model = distributed.wrap(net, dev) if ranks else net  # what steps; `net` is what is saved
    opt = make_optimizer(net, c)
    sched = make_schedule(opt, c)
    average = AveragedModel(net, multi_avg_fn=get_ema_multi_avg_fn(c.ema), use_buffers=True) \
        if c.ema > 0 else None  # what is validated and saved, if on
    make_batch = BatchMaker(view, c, dev)
    weights = steering_weights(view.actions[:, 0], view.task_index, train_idx, c.steer_balance)
    weights = correction_weights(weights, view.correction, train_idx, c.correction_weight)
    batches = batches_for(c.balanced_batches, view.task_index, train_idx, c.batch_size, c.seed,
                          weights)
    baseline = float(((view.actions[val_idx] - view.actions[train_idx].mean(axis=0)) ** 2)
                     .mean()) if len(val_idx) else None
    emit = EventSink(on_event, events_path)

    total_steps = c.epochs * len(batches) if max_steps is None else min(max_steps, c.epochs * len(batches))
    every = max(1, min(EVENT_EVERY, total_steps // 50))  # a short job still draws a curve
    bar = tqdm(total=total_steps, desc=f"train {c.variant}", unit="step", file=sys.stderr,
               disable=not progress or None)
    emit({"type": "start", "variant": c.variant, "preset": c.preset, "device": str(dev),
          "train_frames": int(len(train_idx)), "val_frames": int(len(val_idx)),
          "steps": total_steps, "epochs": c.epochs, "baseline_val_loss": baseline,
          "tasks": trained_tasks})
    step, seen, train_time, data_time = 0, 0, 0.0, 0.0
    metrics: dict = {}
    net.train()
    try:
        for epoch in range(c.epochs):
            # the loss sum stays on the device: reading it every step would make a GPU
            # finish each step before the next batch is queued
            t_epoch, running, count = time.perf_counter(), torch.zeros((), device=dev), 0
            t = time.perf_counter()
            # Prepared in this thread: a prefetch thread was tried and cost 20-30 % on 2 cores
            # (its tensor ops and the step's fight for the same cores; docs/results.md).
            for batch_idx in batches:
                if stop is not None and stop.is_set():
                    raise Cancelled()
                x, task, env, act = make_batch(distributed.shard(batch_idx, ranks))
                data_time += time.perf_counter() - t
                action_loss = train_step(model, opt, c, x, task, env, act)
                if average is not None:
                    average.update_parameters(net)
                if dev.type == "cuda" and step % every == 0:
                    torch.cuda.synchronize()
                now = time.perf_counter()
                train_time += now - t  # the step and the making of its batch
                t = now
                seen += len(batch_idx)  # the global batch: every rank's share of it
                running += action_loss.detach()
                count += 1
                step += 1
                bar.update()
                if step % every == 0:
                    ips = seen / train_time
                    mean_loss = float(running) / count
                    bar.set_postfix(loss=f"{mean_loss:.4f}", img_s=f"{ips:.0f}")
                    emit({"type": "step", "epoch": epoch, "step": step,
                          "train_loss": mean_loss, "images_per_s": ips,
                          "data_share": data_time / train_time,
                          "lr": opt.param_groups[0]["lr"]})
                if max_steps is not None and step >= max_steps:
                    break
            sched.step()
            main = ranks is None or ranks.main
            kept = net if average is None else average.module
            val = validate(kept, c, make_batch.images, view, val_idx, dev) if len(val_idx) and main else {}
            metrics = {"epoch": epoch + 1, "train_loss": float(running) / max(count, 1),
                       "images_per_s": seen / max(train_time, 1e-9),
                       "data_share": data_time / max(train_time, 1e-9),
                       "baseline_val_loss": baseline, **val,
                       "epoch_s": time.perf_counter() - t_epoch}
            emit({"type": "epoch", "step": step, **metrics})
            if max_steps is not None and step >= max_steps:
                break
    finally:
        bar.close()
    metrics.update({"steps": step, "train_frames": int(len(train_idx)),
                    "val_frames": int(len(val_idx)), "train_time_s": train_time,
                    "device": str(dev), "episodes": len(view.episode_ids),
                    "correction_frames": int(view.correction[train_idx].sum()),
                    "corrected_checkpoints": view.corrected.get("checkpoints", []),
                    "correction_iterations": view.corrected.get("dagger_iterations", []),
                    "cameras": [list(c) for c in view.cameras],  # evaluation renders these
                    "tasks": ",".join(trained_tasks)})
    if ranks:
        metrics["processes"] = ranks.world
        if not ranks.main:  # rank 0 saves; the others wait so that none exits first
            distributed.barrier()
            return TrainResult(None if out is None else Path(out), metrics, net)
    if average is not None:
        net = average.module
    net = net.cpu().eval()
    path = None if out is None else save_checkpoint(out, net, metrics, view.key, trained_tasks)
    if ranks:
        distributed.barrier()
    emit({"type": "done", "checkpoint": None if path is None else str(path), **metrics})
    return TrainResult(path, metrics, net)
