"""Training configuration: presets (the paper's schedule, a quick CPU one) and the variants
of the paper's Section IV-C as changes to one model, not copies of it."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from errors import SmilError
from sim.tasks import TASKS, check_task_names
from trainer.precision import check_precision

# Flipping a goal-directed task's image swaps the side its goal is on (a door on the left
# becomes a door on the right that the floor does not have), so only the traverse tasks,
# whose mirror images are as valid as the originals, are flipped by default.
DEFAULT_FLIP_TASKS = ("traverse_hallway", "traverse_classroom")
# Backbones trainer/models.py builds. "lite" is "compact" at half the multiply-adds (16 and 32
# channels in its first two convolutions, the second 3 x 3): about twice the images a second
# on a 2-core CPU at 160 x 120, where "compact" trains an ensemble of three for half an hour.
BACKBONES = ("compact", "lite", "resnet18")
MAX_MEMBERS = 16  # networks in an ensemble (each a full training)
MAX_CROP_SHIFT = 0.5  # of the size: a crop shifted further would be mostly repeated border
MAX_STEER_WEIGHT = 100.0  # the steering's error at most this many times the throttle's
MIN_INPUT, MAX_INPUT = 16, 1024  # pixels each way of the network's input


class ConfigError(SmilError, ValueError):
    """A training configuration that cannot be: an unknown variant, preset, key or value."""


@dataclass(frozen=True)
class TrainConfig:
    variant: str = "smil"
    preset: str = "cpu-quick"
    backbone: str = "compact"  # one of BACKBONES
    pretrained: str | None = None  # "imagenet" (torchvision's file, if cached) or a path
    input_size: tuple[int, int] = (80, 60)  # width, height
    epochs: int = 8
    batch_size: int = 128
    optimizer: str = "adamw"  # sgd | adamw
    lr: float = 1e-3
    lr_step_epochs: int = 3  # divide the rate by lr_gamma every this many epochs
    lr_gamma: float = 0.1
    momentum: float = 0.9
    weight_decay: float = 5e-4
    dropout: float = 0.2
    hidden: int = 256
    feature_dim: int = 512
    env_loss_weight: float = 0.5
    share_layer2: bool = True  # SMIL's sum over sub-policies' layer-2 outputs
    task_conditioned: bool = True  # False: the plain network, one head
    balanced_batches: bool = True  # exactly batch/4 per task
    env_head: bool = True
    augment: bool = True
    flip_tasks: tuple[str, ...] = DEFAULT_FLIP_TASKS
    contrast: tuple[float, float] = (0.6, 1.4)
    noise_std: float = 0.04
    pixel_dropout: float = 0.02
    crop_shift: float = 0.08  # largest random up or down shift of the crop, a fraction of the height
    # Sideways, a shifted crop is the camera turned by a few degrees with the label kept:
    # at 8 % of the width about 5°, an error the size of the expert's own steering (its
    # std is 0.05 to 0.15). It slows the fit (two epochs on floor 3 fit none of the goal
    # tasks' steering of their own training frames, R² about 0, against 0.36 and 0.17
    # without any shift) but after four epochs the two fit alike, and driven on floor 1
    # neither is ahead (docs/results.md, "A crop that keeps the heading"): kept at 8 %,
    # the paper's random cropping as this trainer has always done it; 0 moves the crop up
    # and down only.
    crop_shift_x: float = 0.08  # largest random sideways shift, a fraction of the width
    # Colour: the simulator's floors and looks come in every hue, and with a few dozen
    # episodes a network learns which colours went with which task and place instead of
    # the geometry (docs/results.md, Table II's ablations: without it a smil trained on
    # floor 3 with random looks drove floor 1's hallway 0 times in 50, with it 32). Not in
    # the paper's list.
    channel_shuffle: float = 0.5  # probability of permuting a sample's RGB channels
    channel_gain: float = 0.2  # each channel scaled by 1 ± this, per sample
    # Turns drawn more often than recorded (trainer/sampler.steering_weights says why):
    # 0 draws frames as recorded (the paper's); 1 draws every |steering| bin as often (up to
    # a cap). 1 by default: trained on 100 generated floors and driven on six it never saw,
    # smil's traverse_classroom went from 15 to 67 % and to_hallway from 0 to 29 % with it,
    # traverse_hallway from 91 to 79 % (docs/results.md, "Turning frames drawn more often").
    steer_balance: float = 1.0
    # The steering's share of the action loss: its error counts this many times the
    # throttle's. The expert's steering has a quarter of its throttle's variance (std 0.05
    # to 0.15 by task), so with both counted alike (1, the paper's MSE) the loss is mostly
    # throttle and a network can end near the mean steering. 4 drove floor 1's traverse
    # classroom better in five paired trainings of six, the goal tasks no better (docs/results.md,
    # "The steering's share of the loss"). The losses shown (train and validation) stay the
    # plain MSE, comparable with the mean's.
    steer_weight: float = 1.0
    # The person's corrections of a deployed policy (storage/training_view.Selection picks
    # them): drawn this many times as often as a demonstration frame of the same task.
    correction_weight: float = 1.0
    # Weights averaged over the last steps (an exponential moving average, decay per step;
    # 0: off, the last step's weights are saved). The saved and validated network is the
    # average, which moves less with the last batches a training seed happened to draw.
    ema: float = 0.0
    # Networks trained apart and averaged (trainer/ensemble.py): 1 is one network, the
    # paper's. Member k of seed s trains with seed s * members + k.
    members: int = 1
    val_fraction: float = 0.15
    seed: int = 0
    amp: bool = True  # mixed precision, on CUDA only
    # on a CPU: fp32, or bf16 mixed precision (trainer/precision.py: about 1.7 times a step
    # where the CPU computes bf16 natively; every table before 2026-12-25 trained in fp32)
    cpu_precision: str = "fp32"
    channels_last: bool = True  # on CUDA only

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        fields = {f.name: f for f in dataclasses.fields(cls)}
        unknown = set(d) - set(fields)
        if unknown:
            raise ConfigError(f"unknown config keys: {', '.join(sorted(unknown))}")
        out = {}
        for k, v in d.items():
            out[k] = tuple(v) if isinstance(v, list) else v
        if "crop_shift" in out and "crop_shift_x" not in out:  # before the two were apart
            out["crop_shift_x"] = out["crop_shift"]
        if out.get("optimizer") == "adam":  # what checkpoints before 2026-12-14 call AdamW
            out["optimizer"] = "adamw"
        return cls(**out)


PRESETS: dict[str, dict] = {
    # Paper Section IV-C. Momentum and input size are not stated there: 0.9 and 224x224.
    "paper": dict(backbone="resnet18", pretrained="imagenet", input_size=(224, 224), epochs=30,
                  batch_size=256, optimizer="sgd", lr=0.01, lr_step_epochs=5, lr_gamma=0.1,
                  momentum=0.9, weight_decay=5e-4),
    # About ten minutes on a 2-core CPU: the compact backbone at 80x60, AdamW.
    "cpu-quick": dict(backbone="compact", pretrained=None, input_size=(80, 60), epochs=8,
                      batch_size=128, optimizer="adamw", lr=1e-3, lr_step_epochs=3, lr_gamma=0.3,
                      weight_decay=1e-5),
}

VARIANTS: dict[str, dict] = {
    "smil": {},
    "multihead": dict(share_layer2=False),
    "plain": dict(task_conditioned=False, balanced_batches=False, share_layer2=False),
    "no_aug": dict(augment=False),
    "no_dropout": dict(dropout=0.0),
    "no_env": dict(env_head=False, env_loss_weight=0.0),
}


def check_input_size(size: tuple[int, int]) -> None:
    """ConfigError unless a network's input size (width, height) is one the trainer takes."""
    if not all(MIN_INPUT <= v <= MAX_INPUT for v in size):
        raise ConfigError(f"input size must be {MIN_INPUT} to {MAX_INPUT} pixels each way, "
                          f"got {size[0]}x{size[1]}")


def check_backbone(name: str) -> None:
    """ConfigError unless trainer/models.py builds a backbone of this name."""
    if name not in BACKBONES:
        raise ConfigError(f"unknown backbone {name!r}; expected one of {', '.join(BACKBONES)}")


def make_config(variant: str = "smil", preset: str = "cpu-quick", **overrides) -> TrainConfig:
    if variant not in VARIANTS:
        raise ConfigError(f"unknown variant {variant!r}; expected one of {', '.join(VARIANTS)}")
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; expected one of {', '.join(PRESETS)}")
    cfg = TrainConfig(variant=variant, preset=preset, **{**PRESETS[preset], **VARIANTS[variant]})
    cfg = dataclasses.replace(cfg, **{k: v for k, v in overrides.items() if v is not None})
    if not 0.0 <= cfg.ema < 1.0:
        raise ConfigError(f"ema is a decay per step in [0, 1), got {cfg.ema}")
    check_input_size(cfg.input_size)
    check_backbone(cfg.backbone)
    check_precision(cfg.cpu_precision, "cpu_precision")
    if not 1 <= cfg.members <= MAX_MEMBERS:
        raise ConfigError(f"members must be 1 to {MAX_MEMBERS}, got {cfg.members}")
    if not 0.0 <= cfg.steer_balance <= 2.0:
        raise ConfigError(f"steer_balance must be in [0, 2], got {cfg.steer_balance}")
    if not 0.0 < cfg.steer_weight <= MAX_STEER_WEIGHT:
        raise ConfigError(f"steer_weight must be in (0, {MAX_STEER_WEIGHT}], got {cfg.steer_weight}")
    if not (0.0 <= cfg.crop_shift <= MAX_CROP_SHIFT and 0.0 <= cfg.crop_shift_x <= MAX_CROP_SHIFT):
        raise ConfigError(f"crop shifts are fractions of the size in [0, {MAX_CROP_SHIFT}], got "
                          f"{cfg.crop_shift} and {cfg.crop_shift_x}")
    if not 0.0 < cfg.correction_weight <= 100.0:
        raise ConfigError(f"correction_weight must be in (0, 100], got {cfg.correction_weight}")
    check_task_names(cfg.flip_tasks, "flip_tasks")
    if cfg.balanced_batches and cfg.batch_size % len(TASKS):
        raise ConfigError(f"balanced batches need a batch size divisible by {len(TASKS)}, "
                         f"got {cfg.batch_size}")
    return cfg


__all__ = ["DEFAULT_FLIP_TASKS", "PRESETS", "TrainConfig", "VARIANTS", "make_config"]
