"""Training batches: the images a step gets, from RAM or from the memmap, augmented in the
gather exactly as the augmenter would augment the stored batch."""

import numpy as np
import torch

import trainer.batches
from tests.trainer.conftest import tiny_config
from trainer.augment import Augmenter, gather_pixels
from trainer.batches import BatchMaker, Images

CPU = torch.device("cpu")
IDX = np.array([7, 2, 30, 2, 11, 0])  # unsorted, with a repeat: as balanced batches draw


def _geometry(view):
    cfg = tiny_config(crop_shift=0.25, crop_shift_x=0.25,
                      flip_tasks=("traverse_hallway", "traverse_classroom"))
    return Augmenter(cfg, CPU, seed=0).geometry(torch.tensor([0, 1, 0, 1, 0, 1]),
                                                *view.images.shape[1:3])


def test_the_gather_crops_and_mirrors_as_the_augmenter_does(tiny_view):
    g = _geometry(tiny_view)
    assert bool(g.flip.any()) and not bool(g.flip.all())
    fused = Images(tiny_view, CPU).batch(IDX, g)
    stored = torch.from_numpy(np.asarray(tiny_view.images)[IDX])
    assert torch.equal(fused, gather_pixels(stored, torch.arange(len(IDX)), g))


def test_batches_from_the_memmap_keep_the_batch_order(tiny_view, monkeypatch):
    in_ram = Images(tiny_view, CPU)
    monkeypatch.setattr(trainer.batches, "IN_MEMORY_LIMIT", 0)  # a set too large for RAM
    from_disk = Images(tiny_view, CPU)
    assert from_disk.source is None
    assert torch.equal(from_disk.batch(IDX), in_ram.batch(IDX))
    assert torch.equal(in_ram.batch(IDX), torch.from_numpy(np.asarray(tiny_view.images)[IDX]))
    g = _geometry(tiny_view)
    assert torch.equal(from_disk.batch(IDX, g), in_ram.batch(IDX, g))


def test_a_batch_holds_its_frames_labels_and_mirrored_steering(tiny_view):
    cfg = tiny_config(contrast=(1.0, 1.0), noise_std=0.0, pixel_dropout=0.0, crop_shift=0.0, crop_shift_x=0.0,
                      channel_shuffle=0.0, channel_gain=0.0,
                      flip_tasks=("traverse_hallway", "traverse_classroom", "to_classroom",
                                  "to_hallway"))
    idx = np.arange(32)
    x, task, env, act = BatchMaker(tiny_view, cfg, CPU)(idx)
    assert x.shape == (32, 3, *tiny_view.images.shape[1:3]) and x.dtype == torch.float32
    assert torch.equal(task, torch.from_numpy(tiny_view.task_index[idx]))
    assert torch.equal(env, torch.from_numpy(tiny_view.environment_index[idx]))
    stored = torch.from_numpy(np.asarray(tiny_view.images)[idx]).permute(0, 3, 1, 2) / 255
    mirrored = act[:, 0] != torch.from_numpy(tiny_view.actions[idx, 0])
    assert 4 < int(mirrored.sum()) < 28
    for i in range(32):  # (a zero steering could be mirrored or not: either image will do)
        straight = torch.allclose(x[i], stored[i], atol=1e-6)
        flipped = torch.allclose(x[i], stored[i].flip(-1), atol=1e-6)
        assert flipped if mirrored[i] else (straight or (flipped and act[i, 0] == 0))
    assert torch.equal(act[:, 1], torch.from_numpy(tiny_view.actions[idx, 1]))
    assert torch.allclose(act[mirrored, 0], -torch.from_numpy(tiny_view.actions[idx, 0])[mirrored])
