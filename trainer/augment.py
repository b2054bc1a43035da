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


class Augmenter:
    def __init__(self, config: TrainConfig, device: torch.device, seed: int = 0):
        self.c = config
        self.gen = torch.Generator(device=device)
        self.gen.manual_seed(seed)
        mask = torch.zeros(len(TASK_INDEX), dtype=torch.bool)
        for t in config.flip_tasks:
            mask[TASK_INDEX[t]] = True
        self.flip_ok = mask.to(device)

    def _u(self, n: int, lo: float, hi: float, device) -> torch.Tensor:
        return lo + (hi - lo) * torch.rand(n, generator=self.gen, device=device)

    def __call__(self, x: torch.Tensor, actions: torch.Tensor, task: torch.Tensor):
        """x: (B, 3, H, W) float in [0, 1]; returns augmented (x, actions)."""
        b, dev = x.shape[0], x.device
        flip = (torch.rand(b, generator=self.gen, device=dev) < 0.5) & self.flip_ok[task]
        x, actions = flip_batch(x, actions, flip)
        x = self._shift_crop(x)
        mean = x.mean(dim=(1, 2, 3), keepdim=True)
        x = (x - mean) * self._u(b, *self.c.contrast, dev).view(-1, 1, 1, 1) + mean
        x = x + torch.randn(x.shape, generator=self.gen, device=dev) * \
            self._u(b, 0.0, self.c.noise_std, dev).view(-1, 1, 1, 1)
        keep = torch.rand((b, 1, *x.shape[2:]), generator=self.gen, device=dev) >= self.c.pixel_dropout
        return (x * keep).clamp_(0.0, 1.0), actions

    def _shift_crop(self, x: torch.Tensor) -> torch.Tensor:
        """A crop shifted by up to crop_shift of the size, resampled to the same size."""
        b = x.shape[0]
        s = self.c.crop_shift
        theta = torch.zeros((b, 2, 3), device=x.device, dtype=x.dtype)
        scale = 1.0 - s
        theta[:, 0, 0] = scale
        theta[:, 1, 1] = scale
        theta[:, 0, 2] = self._u(b, -s, s, x.device)
        theta[:, 1, 2] = self._u(b, -s, s, x.device)
        grid = F.affine_grid(theta, list(x.shape), align_corners=False)
        return F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)


def flip_batch(x: torch.Tensor, actions: torch.Tensor, flip: torch.Tensor):
    """Mirror the flagged images left-right and negate their steering; throttle stays."""
    if not bool(flip.any()):
        return x, actions
    x = torch.where(flip.view(-1, 1, 1, 1), x.flip(-1), x)
    sign = torch.ones_like(actions)
    sign[:, 0] = torch.where(flip, -1.0, 1.0)
    return x, actions * sign
