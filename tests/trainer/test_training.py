"""Batches, augmentation, the schedule, overfitting a tiny set."""

import numpy as np
import pytest
import torch

from tests.trainer.conftest import tiny_config
from trainer.augment import Augmenter, flip_batch
from trainer.config import make_config
from trainer.models import build_model
from trainer.sampler import BalancedBatches, ShuffledBatches
from trainer.train import make_optimizer, make_schedule, train


def test_balanced_batches_hold_exactly_a_quarter_of_each_task():
    task = np.array([0] * 100 + [1] * 7 + [2] * 40 + [3] * 13)
    idx = np.arange(len(task))
    batches = BalancedBatches(task, idx, 32, seed=1)
    seen = 0
    for b in batches:
        assert np.bincount(task[b], minlength=4).tolist() == [8, 8, 8, 8]
        seen += 1
    assert seen == len(task) // 32


def test_balanced_batches_need_every_task():
    with pytest.raises(ValueError, match="no frames of to_hallway"):
        BalancedBatches(np.array([0, 1, 2] * 10), np.arange(30), 8)


def test_shuffled_batches_cover_the_data_unbalanced():
    b = list(ShuffledBatches(np.arange(100), 10, seed=0))
    assert sorted(np.concatenate(b).tolist()) == list(range(100))


def test_flip_negates_steering_and_nothing_else():
    x = torch.rand(4, 3, 6, 8)
    a = torch.tensor([[0.3, 0.5], [-0.2, 0.1], [0.7, -0.4], [0.0, 0.9]])
    flip = torch.tensor([True, False, True, False])
    y, b = flip_batch(x, a, flip)
    assert torch.equal(b[:, 1], a[:, 1])
    assert torch.equal(b[:, 0], torch.tensor([-0.3, -0.2, -0.7, 0.0]))
    assert torch.equal(y[0], x[0].flip(-1)) and torch.equal(y[1], x[1])


def test_augmenter_flips_only_the_allowed_tasks():
    cfg = tiny_config(contrast=(1.0, 1.0), noise_std=0.0, pixel_dropout=0.0, crop_shift=0.0)
    aug = Augmenter(cfg, torch.device("cpu"), seed=0)
    a = torch.tensor([[0.5, 0.5]] * 400)
    task = torch.tensor([0] * 100 + [1] * 100 + [2] * 100 + [3] * 100)
    _, out = aug(torch.rand(400, 3, 6, 8), a.clone(), task)
    flipped = out[:, 0] < 0
    assert 20 < int(flipped[:100].sum()) < 80 and 20 < int(flipped[100:200].sum()) < 80
    assert not bool(flipped[200:].any())  # goal-directed tasks are never mirrored by default
    assert torch.equal(out[:, 1], a[:, 1])


def test_shift_crop_moves_each_image_by_whole_pixels_with_the_border_repeated():
    cfg = tiny_config(crop_shift=0.25)
    aug = Augmenter(cfg, torch.device("cpu"), seed=3)
    x = torch.rand(16, 3, 8, 12)
    out = aug._shift_crop(x)
    padded = torch.nn.functional.pad(x, (3, 3, 2, 2), mode="replicate")
    shifts = set()
    for i in range(16):  # each output is some (dy, dx) window of its own padded image
        found = [(dy, dx) for dy in range(5) for dx in range(7)
                 if torch.equal(out[i], padded[i, :, dy:dy + 8, dx:dx + 12])]
        assert found, f"image {i} is not a shifted window"
        shifts.add(found[0])
    assert len(shifts) > 4  # drawn per sample


def test_pixel_dropout_zeroes_about_its_fraction_per_sample():
    cfg = tiny_config(contrast=(1.0, 1.0), noise_std=0.0, pixel_dropout=0.1, crop_shift=0.0)
    aug = Augmenter(cfg, torch.device("cpu"), seed=0)
    out, _ = aug(torch.full((64, 3, 20, 30), 0.5), torch.zeros(64, 2), torch.full((64,), 2))
    dropped = (out == 0).all(dim=1).float().mean(dim=(1, 2))  # whole pixels, all channels
    assert 0.07 < float(dropped.mean()) < 0.13
    assert len({tuple(m.flatten().tolist()) for m in (out == 0)[:, 0]}) > 32  # masks differ


def test_paper_schedule_divides_the_rate_by_ten_every_five_epochs():
    cfg = make_config("smil", "paper", backbone="compact", pretrained=None, input_size=(32, 24))
    assert (cfg.lr, cfg.epochs, cfg.batch_size, cfg.weight_decay) == (0.01, 30, 256, 5e-4)
    opt = make_optimizer(build_model(cfg), cfg)
    sched = make_schedule(opt, cfg)
    rates = []
    for _ in range(12):
        rates.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    assert rates[:5] == [0.01] * 5
    assert rates[5:10] == pytest.approx([0.001] * 5)
    assert rates[10] == pytest.approx(0.0001)


def test_a_tiny_data_set_can_be_overfitted(tiny_view, tmp_path):
    cfg = tiny_config("no_aug", dropout=0.0, epochs=60, lr=2e-3, lr_step_epochs=100)
    result = train(tiny_view, cfg, tmp_path / "over.ckpt", progress=False)
    net = result.model.eval()
    idx = tiny_view.train_indices
    x = torch.from_numpy(np.ascontiguousarray(tiny_view.images[idx])).permute(0, 3, 1, 2).float() / 255
    with torch.no_grad():
        pred, _ = net(x, torch.from_numpy(tiny_view.task_index[idx]))
    target = torch.from_numpy(tiny_view.actions[idx])
    mse = float(((pred - target) ** 2).mean())
    var = float(target.var(dim=0).mean())
    assert mse < 0.1 * var, (mse, var)


def test_training_reports_events(tiny_view, tmp_path):
    events = []
    train(tiny_view, tiny_config(epochs=2), tmp_path / "e.ckpt", progress=False,
          on_event=events.append, events_path=tmp_path / "events.jsonl")
    kinds = [e["type"] for e in events]
    assert kinds[0] == "start" and kinds[-1] == "done" and kinds.count("epoch") == 2
    epoch = next(e for e in events if e["type"] == "epoch")
    assert {"train_loss", "val_loss", "env_accuracy", "images_per_s"} <= set(epoch)
    assert len((tmp_path / "events.jsonl").read_text().splitlines()) == len(events)


def test_batches_from_the_memmap_keep_the_batch_order(tiny_view, monkeypatch):
    import trainer.train

    idx = np.array([7, 2, 30, 2, 11, 0])  # unsorted, with a repeat: as balanced batches draw
    in_ram = trainer.train.Images(tiny_view, torch.device("cpu")).batch(idx)
    monkeypatch.setattr(trainer.train, "IN_MEMORY_LIMIT", 0)  # a set too large for RAM
    from_disk = trainer.train.Images(tiny_view, torch.device("cpu"))
    assert from_disk.source is None
    assert torch.equal(from_disk.batch(idx), in_ram)
    want = torch.from_numpy(np.asarray(tiny_view.images)[idx]).permute(0, 3, 1, 2).float() / 255
    assert torch.equal(in_ram, want)
