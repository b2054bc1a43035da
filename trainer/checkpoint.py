"""Checkpoints as safetensors files: the weights, and in the header's metadata the full
config, the preprocessing, the task map, the metrics and the training set's hash.

Loading reads tensors and JSON only: nothing in the file is executed, so a checkpoint may
come from another machine. Anything else (a pickle, a truncated file) is refused.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from errors import SmilError
from sim.tasks import ENVIRONMENTS, TASKS
from trainer.config import TrainConfig
from trainer.models import MEAN, STD, SmilNet, build_model

FORMAT = "smil-checkpoint/1"
MAX_BYTES = 512 * 1024 * 1024


class CheckpointError(SmilError, ValueError):
    pass


@dataclass
class LoadedCheckpoint:
    config: TrainConfig
    state_dict: dict[str, torch.Tensor]
    metrics: dict
    dataset_hash: str
    preprocess: dict
    tasks: list[str]  # the task map, in index order (this build's TASKS)
    environments: list[str]
    trained_tasks: list[str]  # the tasks it had training frames of: the ones it can drive

    def model(self) -> SmilNet:
        net = build_model(_weights_only(self.config))
        net.load_state_dict(self.state_dict)
        return net.eval()


def _weights_only(config: TrainConfig) -> TrainConfig:
    """The config to rebuild a saved model with: its weights are in the file, so nothing
    else is read (`pretrained` names a file on the machine that trained it)."""
    return dataclasses.replace(config, pretrained=None)


def _check_fits(path: Path, config: TrainConfig, state: dict[str, torch.Tensor]) -> None:
    """The model the config describes, built on the meta device (no memory), must have
    exactly the file's tensors: a config cannot make the real build allocate more than
    the file holds."""
    try:
        with torch.device("meta"):
            want = {k: tuple(v.shape) for k, v in build_model(_weights_only(config)).state_dict().items()}
    except (ValueError, TypeError, RuntimeError, OverflowError) as e:
        raise CheckpointError(f"{path}: its config describes no model this build has ({e})") from None
    got = {k: tuple(v.shape) for k, v in state.items()}
    if want != got:
        diff = sorted(set(want) ^ set(got)) or [k for k in want if want[k] != got[k]]
        raise CheckpointError(f"{path}: weights do not fit the model its config describes "
                              f"({len(diff)} tensors differ, first {diff[0]})")


def preprocess_of(config: TrainConfig) -> dict:
    w, h = config.input_size
    return {"input": "jpeg", "resize": "storage.images.decode_resize", "width": w,
            "height": h, "scale": 1 / 255, "mean": list(MEAN), "std": list(STD),
            "layout": "NCHW RGB"}


def save_checkpoint(path: Path | str, net: SmilNet, metrics: dict, dataset_hash: str,
                    trained_tasks: list[str] | None = None) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    meta = {"format": FORMAT, "config": json.dumps(net.config.to_dict()),
            "preprocess": json.dumps(preprocess_of(net.config)), "tasks": json.dumps(list(TASKS)),
            "environments": json.dumps(list(ENVIRONMENTS)), "metrics": json.dumps(metrics),
            "dataset_hash": dataset_hash,
            "trained_tasks": json.dumps(list(TASKS) if trained_tasks is None else trained_tasks)}
    tmp = path.with_name(path.name + ".tmp")
    save_file(state, str(tmp), metadata=meta)
    tmp.replace(path)
    return path


def read_metadata(path: Path | str) -> dict[str, str]:
    from safetensors import safe_open

    path = Path(path)
    _check_size(path)
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
    except (SafetensorError, OSError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{path}: not a SMIL checkpoint (not a safetensors file: {e})") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a SMIL checkpoint (format {meta.get('format')!r}, "
                              f"expected {FORMAT!r})")
    return meta


def load_checkpoint(path: Path | str) -> LoadedCheckpoint:
    meta = read_metadata(path)
    try:
        config = TrainConfig.from_dict(json.loads(meta["config"]))
        state = load_file(str(path))
        ckpt = LoadedCheckpoint(config, state, json.loads(meta.get("metrics", "{}")),
                          meta.get("dataset_hash", ""), json.loads(meta["preprocess"]),
                          json.loads(meta["tasks"]), json.loads(meta["environments"]),
                          # a checkpoint from before the field was trained on every task
                          json.loads(meta.get("trained_tasks", json.dumps(list(TASKS)))))
    except (KeyError, ValueError, TypeError, SafetensorError) as e:
        raise CheckpointError(f"{path}: damaged SMIL checkpoint ({e})") from None
    if ckpt.tasks != list(TASKS):
        raise CheckpointError(f"{path}: trained for tasks {ckpt.tasks}, this build has {list(TASKS)}")
    if not ckpt.trained_tasks or not set(ckpt.trained_tasks) <= set(TASKS):
        raise CheckpointError(f"{path}: damaged SMIL checkpoint (trained_tasks {ckpt.trained_tasks})")
    _check_fits(Path(path), config, state)
    try:
        ckpt.model()
    except RuntimeError as e:
        raise CheckpointError(f"{path}: weights do not fit the model its config describes: {e}") \
            from None
    return ckpt


def _check_size(path: Path) -> None:
    try:
        size = path.stat().st_size
    except OSError as e:
        raise CheckpointError(f"{path}: cannot read ({e.strerror})") from None
    if size > MAX_BYTES:
        raise CheckpointError(f"{path}: {size} bytes is larger than the {MAX_BYTES} allowed")
