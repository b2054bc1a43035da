"""Ensembles: `config.members` networks trained one after another, each exactly as `train`
trains one network with its own seed (first weights, batches, validation episodes), saved
as one checkpoint whose model averages their commands (trainer.models.EnsembleNet): the
runtime, the exports and deployment take it as they take one network."""

from __future__ import annotations

import dataclasses
import statistics
import threading
from collections.abc import Callable
from pathlib import Path

from storage.training_view import TrainingView
from trainer.checkpoint import save_checkpoint
from trainer.config import TrainConfig
from trainer.models import EnsembleNet
from trainer.train import EventSink, TrainResult, train


def member_seeds(seed: int, members: int) -> list[int]:
    """Member k of training seed s trains with seed s * members + k: the seeds of
    different training seeds never overlap, and seed 0's members are the single
    networks of seeds 0, 1, ..."""
    return [seed * members + k for k in range(members)]


def train_members(view: TrainingView, config: TrainConfig, out: Path | str,
                  device: str | None = None, on_event: Callable[[dict], None] | None = None,
                  events_path: Path | None = None, stop: threading.Event | None = None,
                  progress: bool = True, max_steps: int | None = None) -> TrainResult:
    """Train `config` (one network, or its members) on `view` and save the checkpoint to
    `out`. Each member trains on the view split with its own seed (`view.split`), as the
    single network of that seed would."""
    if config.members == 1:
        return train(view, config, out, device, on_event, events_path, stop, progress, max_steps)
    emit = EventSink(on_event, events_path)
    results: list[TrainResult] = []
    for k, seed in enumerate(member_seeds(config.seed, config.members)):
        # one curve for the whole ensemble: steps count on from the members before,
        # the members' own "done" (they are not saved) gives way to the ensemble's
        before = sum(r.metrics["steps"] for r in results)

        def member_event(ev: dict, k=k, before=before) -> None:
            if ev["type"] == "done":
                return
            ev = {**ev, "member": k, "members": config.members}
            if "step" in ev:
                ev["step"] += before
            if ev["type"] == "start":
                ev["steps"] = before + ev["steps"] * (config.members - k)
            emit(ev)

        member = dataclasses.replace(config, members=1, seed=seed)
        results.append(train(view.split(config.val_fraction, seed), member, None, device,
                             member_event, None, stop, progress, max_steps))
    net = EnsembleNet(config)
    for m, r in zip(net.members, results):
        m.load_state_dict(r.model.state_dict())
    metrics = ensemble_metrics([r.metrics for r in results], config)
    path = save_checkpoint(out, net.eval(), metrics, view.key, metrics["tasks"].split(","))
    emit({"type": "done", "checkpoint": str(path), **metrics})
    return TrainResult(path, metrics, net)


def ensemble_metrics(ms: list[dict], config: TrainConfig) -> dict:
    """The first member's metrics, with what differs between members summed (steps, time)
    or averaged (losses), and each member's validation loss."""
    out = {**ms[0], "members": config.members,
           "member_seeds": member_seeds(config.seed, config.members),
           "steps": sum(m["steps"] for m in ms), "train_time_s": sum(m["train_time_s"] for m in ms),
           "images_per_s": statistics.fmean(m["images_per_s"] for m in ms)}
    for key in ("val_loss", "baseline_val_loss", "env_accuracy", "train_loss"):
        values = [m.get(key) for m in ms]
        out[key] = statistics.fmean(values) if None not in values else None
    if None not in (losses := [m.get("val_loss") for m in ms]):
        out["member_val_losses"] = losses
    out["tasks"] = ",".join(t for t in ms[0]["tasks"].split(",")  # what every member can drive
                            if all(t in m["tasks"].split(",") for m in ms))
    return out
