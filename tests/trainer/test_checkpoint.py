"""Checkpoints round-trip, exports act like eager, nothing in a file is executed."""

import logging
import pickle

import numpy as np
import pytest
import torch
import torchvision

from sim.tasks import ENVIRONMENTS, TASKS
from storage.datadir import DataDir
from storage.training_view import Selection, training_view
from tests.storage.helpers import record
from tests.trainer.conftest import SIZE, tiny_config
from trainer.checkpoint import CheckpointError, load_checkpoint, read_metadata
from trainer.models import ResNet18Backbone
from trainer.runtime import PolicyRuntime, export_onnx, export_torchscript
from trainer.train import train


@pytest.fixture(scope="module")
def ckpt(tiny_view, tmp_path_factory):
    path = tmp_path_factory.mktemp("ckpt") / "policy.ckpt"
    train(tiny_view, tiny_config(epochs=1), path, progress=False)
    return path


def test_checkpoint_holds_config_preprocessing_tasks_metrics_and_data_hash(ckpt, tiny_view):
    meta = read_metadata(ckpt)
    c = load_checkpoint(ckpt)
    assert c.config == tiny_config(epochs=1)
    assert c.preprocess["width"] == SIZE[0] and c.preprocess["height"] == SIZE[1]
    assert c.tasks == ["traverse_hallway", "traverse_classroom", "to_classroom", "to_hallway"]
    assert c.dataset_hash == tiny_view.key and "val_loss" in c.metrics
    assert meta["format"] == "smil-checkpoint/1"


def test_round_trip_and_exports_give_the_same_actions(ckpt, tiny_view, tmp_path):
    images = np.ascontiguousarray(tiny_view.images[:8])
    tasks = tiny_view.task_index[:8]
    eager = PolicyRuntime.load(ckpt).act_batch(images, tasks)
    again = PolicyRuntime.load(ckpt).act_batch(images, tasks)
    assert np.array_equal(eager, again)
    ts = export_torchscript(ckpt, tmp_path / "p.pt")
    assert np.allclose(PolicyRuntime.load(ckpt, "torchscript", ts).act_batch(images, tasks), eager,
                       atol=1e-6)
    onnx_file = export_onnx(ckpt, tmp_path / "p.onnx")
    assert np.allclose(PolicyRuntime.load(ckpt, "onnx", onnx_file).act_batch(images, tasks), eager,
                       atol=1e-4)


def test_runtime_preprocesses_exactly_as_training(ckpt, tiny_view, tmp_path):
    data = DataDir(tiny_view.path.parent.parent)
    ep_id = tiny_view.episode_ids[0]
    row = int(np.flatnonzero(tiny_view.episode_index == 0)[3])
    with data.open_episode(ep_id) as v:
        jpeg = v.frame(int(tiny_view.frame_index[row])).jpeg
    rt = PolicyRuntime.load(ckpt)
    assert np.array_equal(rt.preprocess(jpeg), tiny_view.images[row])
    a = rt.act("to_classroom", jpeg=jpeg)
    assert -1 <= a.steering <= 1 and -1 <= a.throttle <= 1


class Evil:
    def __reduce__(self):
        return (print, ("this ran",))


@pytest.mark.parametrize("make", ["pickle_with_code", "torch_save", "garbage", "empty"])
def test_anything_but_a_smil_checkpoint_is_refused(make, tmp_path, capsys):
    path = tmp_path / f"{make}.ckpt"
    if make == "pickle_with_code":
        path.write_bytes(pickle.dumps({"weights": Evil()}))
    elif make == "torch_save":
        torch.save({"state_dict": {"w": torch.zeros(2)}, "config": object.__new__(Evil)}, path)
    elif make == "garbage":
        path.write_bytes(b"\x00\x01not a checkpoint" * 10)
    else:
        path.write_bytes(b"")
    with pytest.raises(CheckpointError, match="not a SMIL checkpoint"):
        load_checkpoint(path)
    assert "this ran" not in capsys.readouterr().out


def test_pretrained_weights_from_a_file(tmp_path):
    net = torchvision.models.resnet18(weights=None)
    path = tmp_path / "resnet18.pth"
    torch.save(net.state_dict(), path)
    backbone = ResNet18Backbone(str(path))
    assert torch.equal(backbone.net.conv1.weight, net.conv1.weight)
    bad = tmp_path / "bad.pth"
    torch.save({"something": torch.zeros(1)}, bad)
    with pytest.raises(ValueError, match="not a ResNet-18"):
        ResNet18Backbone(str(bad))


def test_missing_imagenet_weights_fall_back_to_random_with_a_log_line(tmp_path, monkeypatch,
                                                                     caplog):
    monkeypatch.setattr(torch.hub, "get_dir", lambda: str(tmp_path))
    with caplog.at_level(logging.WARNING):
        ResNet18Backbone("imagenet")
    assert "random initialisation" in caplog.text


def test_the_robot_side_runtime_does_not_import_the_catalog():
    """A robot only running a policy needs torch and the JPEG step, not SQLModel or alembic."""
    import subprocess
    import sys

    code = ("import sys, trainer.runtime; print(sorted(m for m in sys.modules "
            "if m.split('.')[0] in ('sqlmodel', 'sqlalchemy', 'alembic') "
            "or m in ('storage.catalog', 'storage.training_view')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_checkpoint_knows_the_tasks_it_was_trained_on(ckpt, tmp_path):
    assert load_checkpoint(ckpt).trained_tasks == list(TASKS)  # every task had frames
    data = DataDir(tmp_path / "data")
    for task in ("traverse_hallway", "to_hallway"):
        for _ in range(2):
            record(data, n=24, task=task)
    view = training_view(data, Selection(tasks=("traverse_hallway", "to_hallway")), SIZE,
                         ENVIRONMENTS, val_fraction=0.25)
    out = tmp_path / "two.ckpt"
    train(view, tiny_config(epochs=1), out, progress=False)
    assert load_checkpoint(out).trained_tasks == ["traverse_hallway", "to_hallway"]
