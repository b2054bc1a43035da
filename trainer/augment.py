"""The paper's augmentations (Section III-C) on batches, on whatever device trains.

Per sample: contrast change, additive Gaussian noise, pixel dropout, a random shifted crop,
and a horizontal flip with the steering sign flipped (throttle unchanged) for the tasks
allowed to flip. torchvision's v2 transforms draw one set of parameters per call, so a
batch would share them; these draw them per sample with a few tensor operations instead.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from sim.tasks import TASK_INDEX
from trainer.config import TrainConfig

NOISE_BANK = 512  # noise images and dropout masks drawn once; each sample picks one


class Augmenter:
    def __init__(self, config: TrainConfig, device: torch.device, seed: int = 0):
        self.c = config
        self.gen = torch.Generator(device=device)
        self.gen.manual_seed(seed)
        mask = torch.zeros(len(TASK_INDEX), dtype=torch.bool)
        for t in config.flip_tasks:
            mask[TASK_INDEX[t]] = True
        self.flip_ok = mask.to(device)
        # drawing fresh noise for every pixel of every batch costs a good part of a CPU
        # training step; a bank of noise images, picked and scaled per sample, does not
        # (the same for the dropout masks: drawing 0.6 M uniforms a batch was a third of
        # the augmentation's time)
        self._noise: torch.Tensor | None = None
        self._drop: torch.Tensor | None = None

    def _noise_bank(self, x: torch.Tensor) -> torch.Tensor:
        if self._noise is None or self._noise.shape[1:] != x.shape[1:]:
            self._noise = torch.randn((NOISE_BANK, *x.shape[1:]), generator=self.gen,
                                      device=x.device)
        return self._noise

    def _drop_bank(self, x: torch.Tensor) -> torch.Tensor:
        shape = (NOISE_BANK, 1, *x.shape[2:])
        if self._drop is None or self._drop.shape != shape:
            self._drop = torch.rand(shape, generator=self.gen, device=x.device) < self.c.pixel_dropout
        return self._drop

    def _u(self, n: int, lo: float, hi: float, device) -> torch.Tensor:
        return lo + (hi - lo) * torch.rand(n, generator=self.gen, device=device)

    def __call__(self, x: torch.Tensor, actions: torch.Tensor, task: torch.Tensor):
        """x: (B, 3, H, W) float in [0, 1]; returns augmented (x, actions)."""
        b, dev = x.shape[0], x.device
        flip = (torch.rand(b, generator=self.gen, device=dev) < 0.5) & self.flip_ok[task]
        x, actions = flip_batch(x, actions, flip)
        x = self._shift_crop(x)  # a new tensor: the in-place steps below are safe
        mean = x.mean(dim=(1, 2, 3), keepdim=True)
        x.sub_(mean).mul_(self._u(b, *self.c.contrast, dev).view(-1, 1, 1, 1)).add_(mean)
        pick = torch.randint(0, NOISE_BANK, (b,), generator=self.gen, device=dev)
        x.addcmul_(self._noise_bank(x)[pick], self._u(b, 0.0, self.c.noise_std, dev).view(-1, 1, 1, 1))
        drop = self._drop_bank(x)[torch.randint(0, NOISE_BANK, (b,), generator=self.gen, device=dev)]
        return x.masked_fill_(drop, 0.0).clamp_(0.0, 1.0), actions

    def _shift_crop(self, x: torch.Tensor) -> torch.Tensor:
        """A crop of the same size shifted by up to crop_shift of the size (whole pixels;
        the border repeats), by one gather on the flattened padded image rather than a
        resampling grid."""
        b, c, h, w = x.shape
        py, px = int(round(self.c.crop_shift * h)), int(round(self.c.crop_shift * w))
        if py == 0 and px == 0:
            return x
        padded = F.pad(x, (px, px, py, py), mode="replicate")
        wp = w + 2 * px
        dy = torch.randint(0, 2 * py + 1, (b,), generator=self.gen, device=x.device)
        dx = torch.randint(0, 2 * px + 1, (b,), generator=self.gen, device=x.device)
        grid = (torch.arange(h, device=x.device).view(h, 1) * wp
                + torch.arange(w, device=x.device).view(1, w)).view(1, h * w)
        index = (grid + (dy * wp + dx).view(b, 1)).view(b, 1, h * w).expand(b, c, h * w)
        return padded.flatten(2).gather(2, index).view(b, c, h, w)


def flip_batch(x: torch.Tensor, actions: torch.Tensor, flip: torch.Tensor):
    """Mirror the flagged images left-right and negate their steering; throttle stays."""
    if not bool(flip.any()):
        return x, actions
    idx = flip.nonzero().squeeze(1)
    x = x.index_copy(0, idx, x.index_select(0, idx).flip(-1))
    sign = torch.ones_like(actions)
    sign[:, 0] = torch.where(flip, -1.0, 1.0)
    return x, actions * sign
