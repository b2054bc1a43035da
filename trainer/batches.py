"""Training batches on the device: images gathered from the training view (cropped and
mirrored in the gather when augmenting), the photometric augmentation, and the labels."""

from __future__ import annotations

import numpy as np
import torch

from storage.training_view import TrainingView
from trainer.augment import Augmenter, Geometry, gather_pixels, to_input
from trainer.config import TrainConfig

IN_MEMORY_LIMIT = 6 * 1024**3  # bytes of images copied into RAM; beyond, read the memmap
GPU_SHARE = 0.25  # images this share of free GPU memory or less live on the GPU


class Images:
    """Batches of images from the view: all in RAM when they fit (on a GPU, in its memory
    when they take a quarter of what is free or less), else read from the memmap."""

    def __init__(self, view: TrainingView, device: torch.device):
        self.device = device
        if view.images.nbytes <= IN_MEMORY_LIMIT:
            self.source = torch.from_numpy(np.array(view.images))  # a writable copy in RAM
            if device.type == "cuda" and view.images.nbytes <= GPU_SHARE * _free_memory(device):
                self.source = self.source.to(device)  # batches are gathered on the GPU
            elif device.type == "cuda":
                self.source = self.source.pin_memory()
        else:
            self.source = None
            self.view = view

    @property
    def resident(self) -> bool:
        """Every image already lives where batches are used (RAM for the CPU, the GPU's
        memory for the GPU): a batch is one gather, no copy."""
        return self.source is not None and self.source.device.type == self.device.type

    def batch(self, idx: np.ndarray, geometry: Geometry | None = None) -> torch.Tensor:
        """(B, H, W, 3) uint8 on the device, cropped and mirrored as `geometry` says."""
        if self.resident:  # one gather
            idx_t = torch.from_numpy(idx).to(self.device, non_blocking=True)
            return gather_pixels(self.source, idx_t, geometry)
        if self.source is not None:
            x = self.source[torch.from_numpy(idx)]
        else:  # read the memmap in file order, then put the rows back in the batch's order
            rows, inverse = np.unique(idx, return_inverse=True)
            x = torch.from_numpy(self.view.images[rows][inverse])
        x = x.to(self.device, non_blocking=True)
        if geometry is None:
            return x
        return gather_pixels(x, torch.arange(len(idx), device=self.device), geometry)


def _free_memory(device: torch.device) -> int:
    free, _ = torch.cuda.mem_get_info(device)
    return free


class BatchMaker:
    """idx (frame rows of the view) -> (images, task, environment, actions) on the device,
    augmented as the config says: what one training step consumes."""

    def __init__(self, view: TrainingView, config: TrainConfig, device: torch.device):
        self.view, self.config, self.device = view, config, device
        self.images = Images(view, device)
        self.augment = Augmenter(config, device, config.seed) if config.augment else None
        self.actions = torch.from_numpy(view.actions)
        self.size = view.images.shape[1:3]  # height, width

    def __call__(self, idx: np.ndarray):
        dev = self.device
        task = torch.from_numpy(self.view.task_index[idx]).to(dev, non_blocking=True)
        env = torch.from_numpy(self.view.environment_index[idx]).to(dev, non_blocking=True)
        act = self.actions[torch.from_numpy(idx)].to(dev, non_blocking=True)
        if self.augment is None:
            x = to_input(self.images.batch(idx))
        else:  # crop and flip happen in the gather; contrast, noise, dropout after it
            geometry = self.augment.geometry(task, *self.size)
            x = self.augment.photometric(self.images.batch(idx, geometry))
            act = geometry.mirror_actions(act)
        return model_layout(x, self.config), task, env, act


def model_layout(x: torch.Tensor, config: TrainConfig) -> torch.Tensor:
    """The memory layout the model runs in: channels_last on CUDA when the config asks."""
    if config.channels_last and x.device.type == "cuda":
        return x.contiguous(memory_format=torch.channels_last)
    return x
