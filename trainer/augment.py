"""The paper's augmentations (Section III-C) on batches, on whatever device trains.

Per sample: a random shifted crop, a horizontal flip with the steering sign flipped
(throttle unchanged) for the tasks allowed to flip, a contrast change, additive Gaussian
noise and pixel dropout. torchvision's v2 transforms draw one set of parameters per call,
so a batch would share them; these draw them per sample with a few tensor operations.

The work is split in two so that it costs little beside a CPU training step:
- geometry (crop and flip) is an index of source pixels, applied while the batch is
  gathered from the uint8 images (`gather_pixels`): one copy of a quarter of the bytes
  of a float batch, with nothing padded or flipped in memory;
- photometry (contrast, noise, dropout, clamp) is a few in-place passes over the float
  batch; noise and dropout masks are windows of banks drawn once, so no copy is made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from sim.tasks import TASK_INDEX
from trainer.config import TrainConfig

BANK_IMAGES = 512  # noise images and dropout masks drawn once; each batch reads a window


@dataclass
class Geometry:
    """Where each output pixel of a batch comes from: output (y, x) of sample i is the
    source pixel (rows[i, y], cols[i, x]). Out-of-image shifts repeat the border."""

    rows: torch.Tensor  # (B, H) long
    cols: torch.Tensor  # (B, W) long, reversed for mirrored samples
    flip: torch.Tensor  # (B,) bool

    def mirror_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """Negate the steering of the mirrored samples; throttle stays."""
        sign = torch.ones_like(actions)
        sign[:, 0] = torch.where(self.flip, -1.0, 1.0)
        return actions * sign


def gather_pixels(images: torch.Tensor, idx: torch.Tensor, geometry: Geometry | None) -> torch.Tensor:
    """(N, H, W, 3) uint8 images -> the (B, H, W, 3) batch idx, cropped and mirrored as
    `geometry` says (or as stored), in one gather of whole pixels."""
    if geometry is None:
        return images[idx]
    n, h, w, c = images.shape
    b = len(idx)
    pixel = (idx.view(b, 1, 1) * (h * w) + geometry.rows.view(b, h, 1) * w
             + geometry.cols.view(b, 1, w))
    return images.view(n * h * w, c).index_select(0, pixel.view(-1)).view(b, h, w, c)


def to_input(batch: torch.Tensor) -> torch.Tensor:
    """(B, H, W, 3) uint8 -> the model's (B, 3, H, W) float in [0, 1]."""
    return batch.permute(0, 3, 1, 2).float().div_(255.0)


class Bank:
    """Values drawn once into a flat tensor; a batch reads a window of it at a random
    offset, which is a view: drawing fresh noise for every pixel of every batch costs a
    good part of a CPU training step, and picking bank images per sample copies them.
    The samples of one batch get disjoint windows, so their values are independent.
    With `repeat`, each drawn value repeats that many times in a row (one dropout draw
    for the three channels of a pixel) and windows start on a whole group."""

    def __init__(self, draw, gen: torch.Generator, device: torch.device, repeat: int = 1,
                 seed: int = 0):
        self.draw, self.gen, self.device, self.repeat = draw, gen, device, repeat
        self.values: torch.Tensor | None = None
        # offsets are drawn on the host: reading one drawn on a GPU would wait for it
        self.offsets = np.random.default_rng(seed)

    def window(self, b: int, shape: tuple[int, ...]) -> torch.Tensor:
        size = b * math.prod(shape)
        if self.values is None or len(self.values) < 2 * size:
            n = max(BANK_IMAGES, 2 * b) * math.prod(shape) // self.repeat
            self.values = self.draw(n, generator=self.gen, device=self.device)
            if self.repeat > 1:
                self.values = self.values.repeat_interleave(self.repeat)
        groups = (len(self.values) - size) // self.repeat + 1
        start = self.repeat * int(self.offsets.integers(groups))
        return self.values[start:start + size].view(b, *shape)


class Augmenter:
    def __init__(self, config: TrainConfig, device: torch.device, seed: int = 0):
        self.c = config
        self.device = device
        self.gen = torch.Generator(device=device)
        self.gen.manual_seed(seed)
        mask = torch.zeros(len(TASK_INDEX), dtype=torch.bool)
        for t in config.flip_tasks:
            mask[TASK_INDEX[t]] = True
        self.flip_ok = mask.to(device)
        self.noise = Bank(torch.randn, self.gen, device, seed=seed)
        self.keep = Bank(self._keep_mask, self.gen, device, repeat=3, seed=seed + 1)

    def _keep_mask(self, n: int, generator, device) -> torch.Tensor:
        return (torch.rand(n, generator=generator, device=device) >= self.c.pixel_dropout).float()

    def _u(self, n: int, lo: float, hi: float) -> torch.Tensor:
        return lo + (hi - lo) * torch.rand(n, generator=self.gen, device=self.device)

    def _shift(self, n: int, limit: int) -> torch.Tensor:
        return torch.randint(-limit, limit + 1, (n,), generator=self.gen, device=self.device)

    def geometry(self, task: torch.Tensor, height: int, width: int) -> Geometry:
        """Draw a crop shifted by up to crop_shift of the height and crop_shift_x of the
        width (whole pixels) and a flip (probability 0.5, allowed tasks only) per sample."""
        b, dev = len(task), self.device
        flip = (torch.rand(b, generator=self.gen, device=dev) < 0.5) & self.flip_ok[task]
        py, px = round(self.c.crop_shift * height), round(self.c.crop_shift_x * width)
        rows = (torch.arange(height, device=dev).view(1, -1)
                + self._shift(b, py).view(b, 1)).clamp_(0, height - 1)
        cols = (torch.arange(width, device=dev).view(1, -1)
                + self._shift(b, px).view(b, 1)).clamp_(0, width - 1)
        cols = torch.where(flip.view(b, 1), width - 1 - cols, cols)
        return Geometry(rows, cols, flip)

    def colour(self, b: int) -> tuple[torch.Tensor, torch.Tensor] | None:
        """Per sample, the source channel of each output channel (the RGB channels permuted
        with probability channel_shuffle) and its gain (1 ± channel_gain); None when both
        are off. With floors of every hue, a wall's colour must not tell the policy anything."""
        if not (self.c.channel_shuffle or self.c.channel_gain):
            return None
        dev = self.device
        perm = torch.argsort(torch.rand(b, 3, generator=self.gen, device=dev), dim=1)
        keep = torch.rand(b, generator=self.gen, device=dev) >= self.c.channel_shuffle
        perm = torch.where(keep.view(b, 1), torch.arange(3, device=dev).view(1, 3), perm)
        gain = 1.0 + self.c.channel_gain * (2 * torch.rand(b, 3, generator=self.gen, device=dev) - 1)
        return perm, gain

    def photometric(self, batch: torch.Tensor) -> torch.Tensor:
        """(B, H, W, 3) uint8 -> (B, 3, H, W) float in [0, 1] with a colour change (when
        configured), a contrast change, Gaussian noise and pixel dropout drawn per sample."""
        b, h, w, c = batch.shape
        x = batch.permute(0, 3, 1, 2).float()  # 0..255; the 1/255 is folded in below
        colour = self.colour(b)
        if colour is not None:  # a gather of whole channel planes, then their gains
            perm, gain = colour
            x = x.gather(1, perm.view(b, c, 1, 1).expand(b, c, h, w)).mul_(gain.view(b, c, 1, 1))
        mean = x.mean(dim=(1, 2, 3), keepdim=True)
        a = self._u(b, *self.c.contrast).view(-1, 1, 1, 1)
        x.mul_(a / 255.0).add_((1.0 - a) * mean / 255.0)  # (x - mean) * a + mean, in [0, 1]
        # the windows are laid out like x (channels last), so each pass is one sweep
        noise = self.noise.window(b, (h, w, c)).permute(0, 3, 1, 2)
        x.addcmul_(noise, self._u(b, 0.0, self.c.noise_std).view(-1, 1, 1, 1))
        x.mul_(self.keep.window(b, (h, w, c)).permute(0, 3, 1, 2))
        return x.clamp_(0.0, 1.0)
