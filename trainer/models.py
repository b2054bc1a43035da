"""The SMIL network and its baselines: one model, switched by the config.

Backbone -> f (512-d) -> environment head (linear, 2 classes)
                      -> four sub-policies, each FC-ReLU-(dropout)-FC-ReLU-(dropout)-FC.
SMIL: j = sum_i h2^i over all sub-policies; the task selects which layer 3 reads j.
multihead: task t's layer 3 reads its own h2^t. plain: one sub-policy, no task input.
With `members` > 1 the model is an ensemble of that many such networks, trained apart
(trainer/ensemble.py), whose commands are averaged.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import torch
import torch.nn as nn

from errors import UsageError
from sim.tasks import ENVIRONMENTS, TASKS
from trainer.config import BACKBONES as BACKBONE_NAMES
from trainer.config import TrainConfig, check_backbone

log = logging.getLogger(__name__)

# ImageNet statistics: the resnet18 weights expect them; the compact net learns with them too.
MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)


# (out channels, kernel, stride) of each convolution of the compact backbones
COMPACT_LAYERS = ((24, 5, 2), (36, 5, 2), (48, 3, 2), (32, 3, 1))
LITE_LAYERS = ((16, 5, 2), (32, 3, 2), (48, 3, 2), (32, 3, 1))  # half compact's multiply-adds


class CompactBackbone(nn.Module):
    """Four convolutions for CPUs; keeps a coarse spatial layout (where the obstacles are)."""

    def __init__(self, feature_dim: int = 512, input_size: tuple[int, int] = (80, 60),
                 layers: tuple[tuple[int, int, int], ...] = COMPACT_LAYERS):
        super().__init__()

        def block(cin, cout, k, s):
            return nn.Sequential(nn.Conv2d(cin, cout, k, s, k // 2, bias=False),
                                 nn.BatchNorm2d(cout), nn.ReLU(inplace=True))

        channels = [3] + [c for c, _, _ in layers]
        self.convs = nn.Sequential(*(block(cin, cout, k, s) for cin, (cout, k, s)
                                     in zip(channels, layers)))
        w, h = input_size
        with torch.no_grad():
            flat = self.convs(torch.zeros(1, 3, h, w)).numel()
        # the whole (small) map is flattened: an average pool would forget where things are
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(flat, feature_dim), nn.ReLU(inplace=True))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.convs(x))


class ResNet18Backbone(nn.Module):
    """torchvision's ResNet-18 without its classifier, average pool kept: 512-d."""

    def __init__(self, pretrained: str | None = None):
        super().__init__()
        import torchvision  # here, not at the top: it takes seconds to import and only this needs it

        net = torchvision.models.resnet18(weights=None)
        load_pretrained(net, pretrained)
        net.fc = nn.Identity()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def load_pretrained(net: nn.Module, pretrained: str | None) -> str:
    """ImageNet weights from torchvision's cache file or a given path; never downloads.
    Returns what was loaded ("random" when nothing was)."""
    if pretrained is None:
        log.info("resnet18: random initialisation (no pretrained weights asked for)")
        return "random"
    if pretrained == "imagenet":
        import torchvision

        weights = torchvision.models.ResNet18_Weights.IMAGENET1K_V1
        path = Path(torch.hub.get_dir()) / "checkpoints" / Path(weights.url).name
        if not path.exists():
            log.warning("resnet18: torchvision's ImageNet weights are not on this machine (%s); "
                        "using random initialisation. Put the file there or pass a path.", path)
            return "random"
    else:
        path = Path(pretrained)
        if not path.exists():
            raise FileNotFoundError(f"pretrained weights file {path} does not exist")
    state = torch.load(path, map_location="cpu", weights_only=True)
    state = {k: v for k, v in state.items() if not k.startswith("fc.")}
    missing, unexpected = net.load_state_dict(state, strict=False)
    missing = [k for k in missing if not k.startswith("fc.")]
    if missing or unexpected:
        raise UsageError(f"{path} is not a ResNet-18 state dict (missing {missing[:3]}, "
                         f"unexpected {unexpected[:3]})")
    log.info("resnet18: loaded pretrained weights from %s", path)
    return str(path)


BACKBONES = {"compact": lambda c: CompactBackbone(c.feature_dim, c.input_size),
             "lite": lambda c: CompactBackbone(c.feature_dim, c.input_size, LITE_LAYERS),
             "resnet18": lambda c: ResNet18Backbone(c.pretrained)}
assert tuple(BACKBONES) == BACKBONE_NAMES, "trainer/config.py names the backbones built here"


class SubPolicy(nn.Module):
    def __init__(self, feature_dim: int, hidden: int, dropout: float):
        super().__init__()
        self.l1 = nn.Linear(feature_dim, hidden)
        self.l2 = nn.Linear(hidden, hidden)
        self.l3 = nn.Linear(hidden, 2)
        self.drop = nn.Dropout(dropout)

    def layer2(self, f: torch.Tensor) -> torch.Tensor:
        h1 = self.drop(torch.relu(self.l1(f)))
        return self.drop(torch.relu(self.l2(h1)))


class SmilNet(nn.Module):
    def __init__(self, config: TrainConfig):
        super().__init__()
        check_backbone(config.backbone)  # a config read from an old or edited checkpoint too
        self.config = config
        self.backbone = BACKBONES[config.backbone](config)
        n_heads = len(TASKS) if config.task_conditioned else 1
        # one module per task: never `[SubPolicy(...)] * 4`, which shares one module four times
        self.policies = nn.ModuleList(
            [SubPolicy(config.feature_dim, config.hidden, config.dropout) for _ in range(n_heads)])
        self.env_head = nn.Linear(config.feature_dim, len(ENVIRONMENTS)) if config.env_head else None
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, images: torch.Tensor, task: torch.Tensor):
        """images: (B, 3, H, W) in [0, 1]; task: (B,) int64. Returns (actions (B, 2),
        environment logits (B, 2) or None)."""
        f = self.backbone((images - self.mean) / self.std)
        env = self.env_head(f) if self.env_head is not None else None
        if not self.config.task_conditioned:
            p = self.policies[0]
            return p.l3(p.layer2(f)), env
        h2 = torch.stack([p.layer2(f) for p in self.policies], dim=1)  # (B, 4, hidden)
        if self.config.share_layer2:
            j = h2.sum(dim=1)
            outs = torch.stack([p.l3(j) for p in self.policies], dim=1)  # (B, 4, 2)
        else:
            outs = torch.stack([p.l3(h2[:, i]) for i, p in enumerate(self.policies)], dim=1)
        # gathering the task's output routes the gradient only into that task's layer 3
        idx = task.view(-1, 1, 1).expand(-1, 1, 2)
        return outs.gather(1, idx).squeeze(1), env


class EnsembleNet(nn.Module):
    """`config.members` networks of one config, each trained on its own (its own first
    weights, batches and validation episodes): the command is the mean of theirs, each
    clipped to the action range first, so one member's runaway output counts as a full
    command and no more. Why: at a few dozen demonstrations per task, which of the four
    tasks a single network drives well swings with its training seed (docs/results.md)."""

    def __init__(self, config: TrainConfig):
        super().__init__()
        self.config = config
        member = dataclasses.replace(config, members=1)
        self.members = nn.ModuleList([SmilNet(member) for _ in range(config.members)])

    def forward(self, images: torch.Tensor, task: torch.Tensor):
        outs = [m(images, task) for m in self.members]
        actions = torch.stack([a.clamp(-1.0, 1.0) for a, _ in outs]).mean(dim=0)
        env = None if outs[0][1] is None else torch.stack([e for _, e in outs]).mean(dim=0)
        return actions, env


def build_model(config: TrainConfig) -> SmilNet | EnsembleNet:
    return EnsembleNet(config) if config.members > 1 else SmilNet(config)
