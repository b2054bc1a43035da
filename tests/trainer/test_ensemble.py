"""Ensembles (`smil train --members K`): K networks trained apart, saved as one checkpoint
that drives with the mean of their commands."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from sim.tasks import ENVIRONMENTS
from storage.training_view import Selection, training_view
from tests.trainer.conftest import SIZE, tiny_config
from trainer.checkpoint import load_checkpoint
from trainer.config import ConfigError
from trainer.ensemble import member_seeds, train_members
from trainer.runtime import PolicyRuntime, export_onnx
from trainer.train import train

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = ROOT / "docs/results/table2-paper-mixed-x3-lite-16/wide/compose.py"


def view(data, seed):
    """The view `smil train --seed SEED` opens (the config's validation share)."""
    return training_view(data, Selection(), SIZE, ENVIRONMENTS, tiny_config().val_fraction, seed)


@pytest.fixture(scope="module")
def ensemble(tiny_data, tmp_path_factory):
    path = tmp_path_factory.mktemp("ensemble") / "policy.ckpt"
    train_members(view(tiny_data, 1), tiny_config(members=2, seed=1), path, progress=False)
    return path


def test_members_are_the_single_networks_of_their_seeds(ensemble, tiny_data, tmp_path):
    assert member_seeds(1, 2) == [2, 3] and member_seeds(0, 3) == [0, 1, 2]
    c = load_checkpoint(ensemble)
    assert c.config.members == 2 and c.config.seed == 1
    assert c.metrics["members"] == 2 and c.metrics["member_seeds"] == [2, 3]
    assert len(c.metrics["member_val_losses"]) == 2
    assert c.metrics["val_loss"] == pytest.approx(np.mean(c.metrics["member_val_losses"]))
    assert list(ensemble.parent.iterdir()) == [ensemble]  # no file of a member's own
    # the members' views are one cache (the frames decoded once), split by their seeds
    assert c.dataset_hash == view(tiny_data, 2).key == view(tiny_data, 3).key
    for k, seed in enumerate([2, 3]):
        single = tmp_path / f"single{seed}.ckpt"
        train(view(tiny_data, seed), tiny_config(seed=seed), single, progress=False)
        weights = load_checkpoint(single).state_dict
        for name, w in weights.items():
            assert torch.equal(c.state_dict[f"members.{k}.{name}"], w), name
    # the results script that composes finished trainings gives the same ensemble and metrics' shape
    composed = tmp_path / "composed.ckpt"
    subprocess.run([sys.executable, str(COMPOSE), str(composed),
                    str(tmp_path / "single2.ckpt"), str(tmp_path / "single3.ckpt")], check=True,
                   env=os.environ | {"PYTHONPATH": str(ROOT)}, capture_output=True)
    made = load_checkpoint(composed)
    assert made.config.members == 2 and made.trained_tasks == c.trained_tasks
    assert set(made.metrics) - {"composed_from"} == set(c.metrics)
    assert made.metrics["member_seeds"] == [2, 3]
    assert all(torch.equal(made.state_dict[n], w) for n, w in c.state_dict.items())


def test_the_ensemble_drives_with_the_mean_of_its_members_clipped_commands(ensemble, tiny_view,
                                                                             tmp_path):
    images = np.ascontiguousarray(tiny_view.images[:8])
    tasks = tiny_view.task_index[:8]
    rt = PolicyRuntime.load(ensemble)
    net = load_checkpoint(ensemble).model()
    x = torch.from_numpy(images.copy()).permute(0, 3, 1, 2).float() / 255.0
    with torch.inference_mode():
        each = [m(x, torch.from_numpy(tasks))[0].clamp(-1, 1).numpy() for m in net.members]
    assert not np.allclose(each[0], each[1])  # two networks, not one twice
    assert np.allclose(rt.act_batch(images, tasks), np.mean(each, axis=0), atol=1e-6)
    exported = export_onnx(ensemble, tmp_path / "ensemble.onnx")  # deploys as one network
    assert np.allclose(PolicyRuntime.load(ensemble, "onnx", exported).act_batch(images, tasks),
                       rt.act_batch(images, tasks), atol=1e-4)


def test_member_counts_out_of_range_are_refused():
    for bad in (0, 17):
        with pytest.raises(ConfigError, match="members"):
            tiny_config(members=bad)
