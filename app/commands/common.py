"""Helpers shared by the subcommands: the data folder, JSON output, argument types."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def default_data_dir() -> Path:
    return Path(os.environ.get("SMIL_DATA_DIR", "data"))


def add_data_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", type=Path, default=default_data_dir(),
                   help="data folder (default: $SMIL_DATA_DIR or ./data)")


CLUTTER_HELP = ("random: the loose obstacles (all in a hallway, what stands against a classroom's wall) "
                "stand elsewhere for each group of episodes, the floor otherwise the same; doors: "
                "the closed doors move too; full: the closed doors and the classrooms' furniture "
                "move too; pillars: a pillar is added against a wall of each classroom (sim/clutter.py); "
                "evaluation never moves them")


def add_clutter_arg(p: argparse.ArgumentParser, help: str = CLUTTER_HELP,
                    default: object = "fixed") -> None:
    """`--clutter fixed|random|doors|full|pillars`, as every command that collects takes it."""
    from sim.tasks import CLUTTER

    p.add_argument("--clutter", choices=CLUTTER, default=default, help=help)


PRECISION_HELP = ("arithmetic on a CPU: fp32, bf16 (mixed precision: about 1.7 times a training "
                  "step and 2 times an evaluation's batched forward where the CPU computes bf16 "
                  "natively, commands within about 1e-3 of fp32's) or auto (bf16 where native, "
                  "else fp32; trainer/precision.py)")


def add_precision_arg(p: argparse.ArgumentParser, help: str = PRECISION_HELP,
                      default: object = "fp32") -> None:
    """`--precision auto|fp32|bf16`, as every command that trains or drives a policy takes it;
    `auto` is resolved as it is read, so what is recorded is what ran."""
    from trainer.precision import CHOICES

    p.add_argument("--precision", type=precision_choice, metavar="|".join(CHOICES),
                   default=default, help=help)


def precision_choice(text: str) -> str:
    """auto, fp32 or bf16 (an argparse type): what runs, `auto` resolved for this CPU."""
    from errors import UsageError
    from trainer.precision import resolve

    try:
        return resolve(text)
    except UsageError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


APPEARANCE_HELP = ("random: each episode sees the floor with other materials, light, fog, colour "
                   "and camera mounting, a third of the materials recoloured; wide: every material "
                   "recoloured and repatterned (sim/appearance.py); evaluation never does")


def add_appearance_arg(p: argparse.ArgumentParser, default: str = "fixed") -> None:
    """`--appearance fixed|random|wide`, as every command that collects takes it."""
    from sim.tasks import APPEARANCE

    p.add_argument("--appearance", choices=APPEARANCE, default=default, help=APPEARANCE_HELP)


def appearance_list(text: str) -> str:
    """Looks of sim/appearance.py separated by commas (an argparse type), kept as one string."""
    from sim.tasks import APPEARANCE

    return ",".join(names_from(APPEARANCE, "appearance")(text))


def _int_at_least(least: int, what: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if v < least:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return v

    return parse


positive_int = _int_at_least(1, "a positive integer")
non_negative_int = _int_at_least(0, "0 or a positive integer")


def names_from(known, what: str, everything: tuple[str, ...] | None = None):
    """An argparse type: names of `known` separated by commas (or `all`, if `everything`)."""
    def parse(text: str) -> tuple[str, ...]:
        if everything is not None and text == "all":
            return everything
        names = tuple(t.strip() for t in text.split(",") if t.strip())
        bad = [t for t in names if t not in known]
        if bad or not names:
            first = "'all' or " if everything is not None else ""
            raise argparse.ArgumentTypeError(f"unknown {what} {', '.join(bad) or text!r}; expected "
                                             f"{first}some of {', '.join(known)}")
        return names
    return parse


def task_list(text: str) -> tuple[str, ...]:
    """`all`, or task names separated by commas (an argparse type)."""
    from sim.tasks import TASKS

    return names_from(TASKS, "task", TASKS)(text)


def task_weights(text: str) -> dict[str, int]:
    """TASK=N pairs separated by commas, e.g. `to_hallway=2` (an argparse type); whether
    each N may be is the plan's to say."""
    from sim.tasks import TASKS

    weights: dict[str, int] = {}
    for pair in (p.strip() for p in text.split(",") if p.strip()):
        task, _, n = pair.partition("=")
        if task.strip() not in TASKS or not n.strip().isdigit():
            raise argparse.ArgumentTypeError(f"expected TASK=N by commas (tasks: {', '.join(TASKS)}), "
                                             f"got {pair!r}")
        weights[task.strip()] = int(n)
    if not weights:
        raise argparse.ArgumentTypeError(f"expected TASK=N by commas, got {text!r}")
    return weights


def flip_list(text: str) -> tuple[str, ...]:
    """The tasks whose images are mirrored in training: `all`, `none` or names."""
    return () if text.strip() == "none" else task_list(text)


FLIP_HELP = ("tasks whose training images are mirrored (steering negated): all, none or names "
             "by commas; default: the traverse tasks (trainer/config.py says why)")


MIRROR_HELP = ("tasks whose command is the mean of the policy's on the frame and on its mirror "
               "image (steering negated back): all, none or names by commas; default none. "
               "For networks trained with those tasks mirrored (docs/results.md, session 35: "
               "where it helped and where it hurt)")


def int_list(text: str) -> tuple[int, ...]:
    """Numbers separated by commas, e.g. DART iterations `0,1,2` (an argparse type)."""
    try:
        values = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}")
    return values


def image_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if w < 8 or h < 8:
        raise argparse.ArgumentTypeError(f"size must be at least 8x8, got {text!r}")
    return w, h


def noise_pair(text: str) -> tuple[float, float]:
    """`--noise STEER[,THROTTLE]`: standard deviations of the supervisor's noise."""
    try:
        parts = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected STEER[,THROTTLE] numbers, got {text!r}") from None
    if len(parts) not in (1, 2) or any(p < 0 for p in parts):
        raise argparse.ArgumentTypeError(f"expected one or two non-negative numbers, got {text!r}")
    return (parts[0], parts[1] if len(parts) == 2 else 0.0)


def write_traces(folder: Path, stem: str, spec, results) -> None:
    """One top-down picture per task of these trials on this floor, FOLDER/STEM-TASK.png
    (`smil eval --trace`, `smil sim expert --trace`), each written file said on stderr."""
    from sim.topdown import save_traces

    for out in save_traces(spec, results, folder, stem):
        print(f"wrote {out}", file=sys.stderr)
