"""`smil serve`'s robot flags, made from the backends' config dataclasses: `--robot` chooses
the backend, and every field of every backend's config is a flag (`--serial`, `--map`, ...).
A field that two backends share (`--map`) is one flag; its help names who reads it."""

from __future__ import annotations

import argparse
import dataclasses
import typing

from app.dataclass_flags import flag, flag_kwargs, from_flags
from app.robots import ROBOTS
from app.robots.base import RobotConfig


def add_robot_flags(parser: argparse.ArgumentParser, default: str = "sim") -> None:
    parser.add_argument("--robot", default=default, choices=sorted(ROBOTS),
                        help=f"robot backend (default: {default})")
    fields: dict[str, list[tuple[str, dataclasses.Field, object]]] = {}
    for kind, backend in ROBOTS.items():
        hints = typing.get_type_hints(backend.config_class)
        for f in dataclasses.fields(backend.config_class):
            fields.setdefault(f.name, []).append((kind, f, hints[f.name]))
    for name, owners in fields.items():
        _, first, annotation = owners[0]
        defaults = {f.default for _, f, _ in owners}
        if len(defaults) > 1:  # one flag, one default: backends that share a field agree on it
            raise TypeError(f"backends disagree on the default of {name}: {sorted(map(str, defaults))}")
        parser.add_argument(flag(name), **flag_kwargs(first, annotation, _help(owners)))


def _help(owners: list[tuple[str, dataclasses.Field, object]]) -> str:
    """The field's help, naming the backends that read it unless all of them do."""
    helps = {f.metadata.get("help", "") for _, f, _ in owners}
    if len(helps) == 1:
        who = "" if len(owners) == len(ROBOTS) else ", ".join(k for k, _, _ in owners) + ": "
        return who + helps.pop()
    return "; ".join(f"{kind}: {f.metadata.get('help', '')}" for kind, f, _ in owners)


def robot_config(args: argparse.Namespace) -> RobotConfig:
    """The chosen backend's config from the parsed flags."""
    return from_flags(ROBOTS[args.robot].config_class, args)
