"""Batches, augmentation, the schedule, overfitting a tiny set."""

import numpy as np
import pytest
import torch

from tests.trainer.conftest import tiny_config
from trainer.augment import Augmenter, Geometry, gather_pixels, to_input
from trainer.config import ConfigError, TrainConfig, make_config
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


def test_balanced_batches_share_out_the_tasks_that_have_frames():
    task = np.array([0] * 50 + [2] * 9 + [3] * 30)  # no traverse_classroom
    batches = BalancedBatches(task, np.arange(len(task)), 32, seed=1)
    assert batches.tasks == ["traverse_hallway", "to_classroom", "to_hallway"]
    for b in batches:
        assert np.bincount(task[b], minlength=4).tolist() == [11, 0, 11, 10]
    with pytest.raises(ValueError, match="no frames to train on"):
        BalancedBatches(task, np.array([], dtype=np.int64), 32)


def test_shuffled_batches_cover_the_data_unbalanced():
    b = list(ShuffledBatches(np.arange(100), 10, seed=0))
    assert sorted(np.concatenate(b).tolist()) == list(range(100))


def test_turns_are_drawn_more_often_with_steering_balance_and_tasks_stay_balanced():
    from trainer.sampler import steering_weights

    rng = np.random.default_rng(0)
    task = np.repeat(np.arange(4), 500)
    steer = np.where(rng.uniform(size=2000) < 0.02, 0.35, 0.01)  # 2 % hard turns
    idx = np.arange(0, 2000, 1)
    assert steering_weights(steer, task, idx, 0.0) is None  # off: frames as recorded
    w = steering_weights(steer, task, idx, 1.0)
    turns = np.abs(steer) > 0.2
    drawn = np.concatenate(list(BalancedBatches(task, idx, 64, seed=2, weights=w)) * 20)
    assert 0.35 < turns[drawn].mean() < 0.65  # two bins drawn alike: about half turns
    assert np.bincount(task[drawn], minlength=4).tolist() == [len(drawn) // 4] * 4
    capped = steering_weights(steer, task, idx, 1.0, cap=3.0)
    drawn = np.concatenate(list(BalancedBatches(task, idx, 64, seed=2, weights=capped)) * 20)
    assert 0.03 < turns[drawn].mean() < 0.1  # at most 3 times the straight frames' weight
    plain = np.concatenate(list(ShuffledBatches(idx, 50, seed=0, weights=w)) * 20)
    assert 0.35 < turns[plain].mean() < 0.65
    with pytest.raises(ValueError, match="steer_balance"):
        make_config(steer_balance=5.0)


def _plain(**kw):
    """An augmenter that changes nothing but what the test turns on."""
    base = dict(contrast=(1.0, 1.0), noise_std=0.0, pixel_dropout=0.0, crop_shift=0.0, crop_shift_x=0.0,
                channel_shuffle=0.0, channel_gain=0.0)
    return Augmenter(tiny_config(**{**base, **kw}), torch.device("cpu"), seed=0)


def _augment(aug, batch, actions, task):
    """A (B, H, W, 3) uint8 batch augmented as a training batch is: (B, 3, H, W) floats and
    the actions with the mirrored samples' steering negated (trainer.batches does these
    steps while it gathers a batch)."""
    geometry = aug.geometry(task, batch.shape[1], batch.shape[2])
    x = aug.photometric(gather_pixels(batch, torch.arange(len(batch)), geometry))
    return x, geometry.mirror_actions(actions)


def _images(n, h=6, w=8):
    return torch.randint(0, 256, (n, h, w, 3), dtype=torch.uint8)


def test_flip_negates_steering_and_nothing_else():
    aug = _plain()
    images = _images(4)
    a = torch.tensor([[0.3, 0.5], [-0.2, 0.1], [0.7, -0.4], [0.0, 0.9]])
    flip = torch.tensor([True, False, True, False])
    cols = torch.where(flip.view(4, 1), 7 - torch.arange(8), torch.arange(8))
    g = Geometry(torch.arange(6).expand(4, 6), cols, flip)
    x = aug.photometric(gather_pixels(images, torch.arange(4), g))
    b = g.mirror_actions(a)
    assert torch.equal(b[:, 1], a[:, 1])
    assert torch.equal(b[:, 0], torch.tensor([-0.3, -0.2, -0.7, 0.0]))
    plain = to_input(images)
    assert torch.allclose(x[0], plain[0].flip(-1)) and torch.allclose(x[1], plain[1])
    assert torch.allclose(x[2], plain[2].flip(-1)) and torch.allclose(x[3], plain[3])


def test_augmenter_flips_only_the_allowed_tasks():
    aug = _plain()
    a = torch.tensor([[0.5, 0.5]] * 400)
    task = torch.tensor([0] * 100 + [1] * 100 + [2] * 100 + [3] * 100)
    images = _images(400)
    x, out = _augment(aug, images, a.clone(), task)
    flipped = out[:, 0] < 0
    assert 20 < int(flipped[:100].sum()) < 80 and 20 < int(flipped[100:200].sum()) < 80
    assert not bool(flipped[200:].any())  # goal-directed tasks are never mirrored by default
    assert torch.equal(out[:, 1], a[:, 1])
    plain = to_input(images)
    for i in range(400):  # the image is mirrored exactly when the steering is
        want = plain[i].flip(-1) if flipped[i] else plain[i]
        assert torch.allclose(x[i], want, atol=1e-6)


def _crop_shifts(aug, n: int = 16) -> set[tuple[int, int]]:
    """The (dy, dx) of each augmented image's window into its own border-repeated image
    (an 8 x 12 image, shifts of up to 2 rows and 3 columns either way)."""
    images = _images(n, 8, 12)
    x, _ = _augment(aug, images, torch.zeros(n, 2), torch.zeros(n, dtype=torch.long))
    padded = torch.nn.functional.pad(to_input(images), (3, 3, 2, 2), mode="replicate")
    shifts = set()
    for i in range(n):
        found = [(dy - 2, dx - 3) for dy in range(5) for dx in range(7)
                 if torch.allclose(x[i], padded[i, :, dy:dy + 8, dx:dx + 12], atol=1e-6)]
        assert found, f"image {i} is not a shifted window"
        shifts.add(found[0])
    return shifts


def test_shift_crop_moves_each_image_by_whole_pixels_with_the_border_repeated():
    shifts = _crop_shifts(_plain(crop_shift=0.25, crop_shift_x=0.25, flip_tasks=()))
    assert len(shifts) > 4  # drawn per sample
    assert any(dx for _, dx in shifts) and any(dy for dy, _ in shifts)


def test_a_crop_without_sideways_shift_moves_up_and_down_only_so_the_heading_keeps_its_label():
    shifts = _crop_shifts(_plain(crop_shift=0.25, crop_shift_x=0.0, flip_tasks=()), n=32)
    assert {dx for _, dx in shifts} == {0} and len({dy for dy, _ in shifts}) > 2
    assert TrainConfig.from_dict(tiny_config(crop_shift_x=0.0).to_dict()).crop_shift_x == 0.0
    legacy = tiny_config(crop_shift=0.03).to_dict()
    del legacy["crop_shift_x"]  # a checkpoint's config from before the two were apart
    assert TrainConfig.from_dict(legacy).crop_shift_x == legacy["crop_shift"]
    with pytest.raises(ConfigError, match="crop shifts"):
        make_config(crop_shift_x=0.8)


def test_contrast_and_noise_are_drawn_per_sample():
    aug = _plain(contrast=(0.5, 1.5), noise_std=0.05)
    images = torch.full((64, 20, 30, 3), 128, dtype=torch.uint8)
    images[:, :, :15] = 64  # two halves, so contrast has something to stretch
    x, _ = _augment(aug, images, torch.zeros(64, 2), torch.full((64,), 2))
    spread = (x[:, :, :, 15:].mean(dim=(1, 2, 3)) - x[:, :, :, :15].mean(dim=(1, 2, 3))) / (64 / 255)
    assert 0.5 - 0.05 < float(spread.min()) and float(spread.max()) < 1.5 + 0.05
    assert float(spread.std()) > 0.1  # a contrast per sample
    residual = x[:, :, :, 15:] - x[:, :, :, 15:].mean(dim=(1, 2, 3), keepdim=True)
    std = residual.std(dim=(1, 2, 3))
    assert float(std.max()) < 0.06 and float(std.std()) > 0.005  # a noise level per sample
    flat = residual.flatten(1)
    corr = torch.corrcoef(flat[:8])  # and independent noise images within a batch
    assert float((corr - torch.eye(8)).abs().max()) < 0.2


def test_colour_changes_permute_and_scale_each_samples_channels():
    aug = _plain(channel_shuffle=0.5, channel_gain=0.2)
    images = torch.zeros((400, 4, 4, 3), dtype=torch.uint8)
    images[..., 0], images[..., 1], images[..., 2] = 200, 100, 10  # three distinct levels
    x, _ = _augment(aug, images, torch.zeros(400, 2), torch.full((400,), 2))
    level = x.mean(dim=(2, 3)) * 255  # (B, 3): per channel
    order = level.argsort(dim=1, descending=True)
    kept = (order == torch.tensor([0, 1, 2])).all(dim=1).float().mean()
    assert 0.5 < float(kept) < 0.7  # unpermuted: half, plus the permutations drawn as identity
    assert len({tuple(o.tolist()) for o in order}) == 6  # every permutation occurs
    brightest = level.max(dim=1).values
    assert 200 * 0.8 - 1 < float(brightest.min()) and float(brightest.max()) < 200 * 1.2 + 1
    assert float(brightest.std()) > 10  # a gain per sample
    off = _augment(_plain(), images, torch.zeros(400, 2), torch.full((400,), 2))[0]
    assert torch.allclose(off.mean(dim=(2, 3)) * 255, torch.tensor([200.0, 100.0, 10.0]), atol=0.5)


def test_pixel_dropout_zeroes_about_its_fraction_per_sample():
    aug = _plain(pixel_dropout=0.1)
    x, _ = _augment(aug, torch.full((64, 20, 30, 3), 128, dtype=torch.uint8), torch.zeros(64, 2),
               torch.full((64,), 2))
    zero = x == 0
    assert torch.equal(zero.all(dim=1), zero.any(dim=1))  # whole pixels, all channels
    dropped = zero.all(dim=1).float().mean(dim=(1, 2))
    assert 0.07 < float(dropped.mean()) < 0.13
    assert len({tuple(m.flatten().tolist()) for m in zero[:, 0]}) > 32  # masks differ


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


def _frames(view, idx):
    """A view's frames as the network takes them, with their task, label and environment."""
    x = torch.from_numpy(np.ascontiguousarray(view.images[idx])).permute(0, 3, 1, 2).float() / 255
    return (x, torch.from_numpy(view.task_index[idx]), torch.from_numpy(view.actions[idx]),
            torch.from_numpy(view.environment_index[idx]))


def test_a_tiny_data_set_can_be_overfitted(tiny_view, tmp_path):
    # frames drawn as recorded: the fit is measured over every frame alike (with turns drawn
    # more often, the straight frames are drawn up to 25 times less and fitted later)
    cfg = tiny_config("no_aug", dropout=0.0, epochs=60, lr=2e-3, lr_step_epochs=100,
                      steer_balance=0.0)
    result = train(tiny_view, cfg, tmp_path / "over.ckpt", progress=False)
    net = result.model.eval()
    x, task, target, _ = _frames(tiny_view, tiny_view.train_indices)
    with torch.no_grad():
        pred, _ = net(x, task)
    mse = float(((pred - target) ** 2).mean())
    var = float(target.var(dim=0).mean())
    assert mse < 0.1 * var, (mse, var)


def test_a_steering_weight_counts_the_steering_error_more_and_the_loss_shown_stays_the_mse(tiny_view):
    from trainer.train import losses

    x, task, actions, env = _frames(tiny_view, tiny_view.train_indices[:32])
    torch.manual_seed(0)
    net = build_model(tiny_config("no_env")).eval()  # no dropout drawn, no environment loss
    out = {w: losses(net, tiny_config("no_env", steer_weight=w), x, task, actions, env) for w in (1.0, 4.0)}
    pred = out[1.0][2]
    steer, throttle = (float(((pred[:, k] - actions[:, k]) ** 2).mean()) for k in (0, 1))
    assert float(out[1.0][0]) == pytest.approx((steer + throttle) / 2, rel=1e-5)  # the paper's MSE
    assert float(out[4.0][0]) == pytest.approx((4 * steer + throttle) / 2, rel=1e-5)
    assert float(out[4.0][1]) == pytest.approx(float(out[1.0][1]), rel=1e-6)  # what is shown
    for bad in (0.0, -1.0, 1000.0):
        with pytest.raises(ConfigError, match="steer_weight"):
            make_config(steer_weight=bad)


def test_a_config_refuses_an_unknown_task_to_mirror():  # built without the CLI's check
    with pytest.raises(ValueError, match="flip_tasks: unknown task fly; expected some of"):
        make_config(flip_tasks=("to_hallway", "fly"))


def test_training_reports_events(tiny_view, tmp_path):
    events = []
    train(tiny_view, tiny_config(epochs=2), tmp_path / "e.ckpt", progress=False,
          on_event=events.append, events_path=tmp_path / "events.jsonl")
    kinds = [e["type"] for e in events]
    assert kinds[0] == "start" and kinds[-1] == "done" and kinds.count("epoch") == 2
    epoch = next(e for e in events if e["type"] == "epoch")
    assert {"train_loss", "val_loss", "env_accuracy", "images_per_s"} <= set(epoch)
    assert len((tmp_path / "events.jsonl").read_text().splitlines()) == len(events)


def test_with_ema_the_saved_weights_are_the_average_over_the_steps(tiny_view, tmp_path):
    from trainer.checkpoint import load_checkpoint

    def moved(cfg, name):
        """How far each saved weight is from where training started, and the checkpoint."""
        torch.manual_seed(cfg.seed)  # as train() does before it builds the network
        start = build_model(cfg).state_dict()
        path = train(tiny_view, cfg, tmp_path / name, progress=False, max_steps=6).checkpoint
        ckpt = load_checkpoint(path)
        far = max(float((ckpt.state_dict[k].float() - v.float()).abs().max())
                  for k, v in start.items() if v.is_floating_point())
        return far, ckpt

    last, _ = moved(tiny_config(lr=1e-2), "last.ckpt")
    held, ckpt = moved(tiny_config(lr=1e-2, ema=0.999999), "ema.ckpt")  # the average barely moves
    assert ckpt.config.ema == 0.999999 and ckpt.metrics["val_loss"] is not None
    assert held < 0.1 * last, (held, last)  # (the average starts at the first step's weights)
    with pytest.raises(Exception, match="ema"):
        tiny_config(ema=1.0)
