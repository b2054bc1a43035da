"""Command-line flags made from a dataclass's fields: `--from-frame` for `from_frame`, the
type from the annotation (`X | None` is X, a `Literal` gives the choices, a bool is a
switch), the help from the field's `metadata["help"]`, required when it has no default.
The robots' configs (`smil serve`) and the episode operations (`smil episodes`) use it."""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing


def flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _unwrap(annotation):
    """`int | None` -> int; anything else unchanged."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return annotation


def flag_kwargs(f: dataclasses.Field, annotation, help_text: str | None = None) -> dict:
    """`add_argument` keywords for field `f` whose resolved type is `annotation`."""
    kind = _unwrap(annotation)
    required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    text = help_text if help_text is not None else f.metadata.get("help", "")
    if kind is bool:
        return {"dest": f.name, "action": "store_true", "help": text}
    choices = typing.get_args(kind) if typing.get_origin(kind) is typing.Literal else None
    out = {"dest": f.name, "type": kind if kind in (int, float) else str, "choices": choices,
           "help": text if required or f.default is None else f"{text} (default: {f.default})"}
    return out | ({"required": True} if required else {"default": f.default})


def add_flags(parser: argparse.ArgumentParser, cls: type, skip: tuple[str, ...] = ()) -> None:
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name not in skip:
            parser.add_argument(flag(f.name), **flag_kwargs(f, hints[f.name]))


def from_flags(cls: type, args: argparse.Namespace, skip: tuple[str, ...] = ()):
    return cls(**{f.name: getattr(args, f.name) for f in dataclasses.fields(cls)
                  if f.name not in skip})
