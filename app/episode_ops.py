"""The edits a person makes to an episode in review, each one object.

An operation's fields are its arguments everywhere: `PATCH /api/episodes/{id}` takes a list
of them as `{"op": "trim", "start": 5, "end": 40}` (a union told apart by `op`, as the
OpenAPI document shows), `smil episodes <op> ID` is made from each one's fields, and the
page sends them. `apply` checks the operation against the episode and changes the episode's
`Edits`; `DataDir.edit` applies several together (all checked before anything is saved) and
keeps the catalog row and the sidecar file in step.

A new operation is one class here and its entry in OPERATIONS (plus, if it stores something
new, a field in `storage/edits.py`, a column in `storage/models.py` and a migration).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, ClassVar, Literal, Union

from pydantic import ConfigDict, Field

from app.http_edge import FrameIndex
from sim.tasks import ENVIRONMENTS, TASK_INDEX, TASKS
from storage.datadir import EditError
from storage.edits import Edits
from storage.models import Episode

Task = Literal[TASKS]
Environment = Literal[ENVIRONMENTS]
MAX_NOTES_CHARS = 10_000
STRICT = ConfigDict(extra="forbid")  # an unknown key in an operation is a 422


def _help(text: str) -> dict:
    return {"help": text}


def _frame_in(ep: Episode, frame: int) -> None:
    if not 0 <= frame < max(ep.frames, 1):
        raise EditError(f"frame {frame} is not in episode {ep.id} ({ep.frames} frames)")


@dataclass(frozen=True)
class Trim:
    """use frames START..END-1 only"""

    __pydantic_config__: ClassVar = STRICT
    start: FrameIndex = field(metadata=_help("first frame used"))
    end: FrameIndex | None = field(default=None, metadata=_help("one past the last frame used "
                                                                "(default: the end)"))
    op: Literal["trim"] = field(default="trim", kw_only=True)

    def apply(self, ep: Episode, edits: Edits) -> None:
        stop = ep.frames if self.end is None else self.end
        if not 0 <= self.start < stop <= ep.frames:
            raise EditError(f"trim {self.start}..{self.end} does not fit episode {ep.id} "
                            f"({ep.frames} frames): need 0 <= start < end <= {ep.frames}")
        edits.trim_start, edits.trim_end = self.start, (None if stop == ep.frames else stop)


@dataclass(frozen=True)
class Relabel:
    """set the task, for the whole episode or from a frame on"""

    __pydantic_config__: ClassVar = STRICT
    task: Task = field(metadata=_help("the task the frames show"))
    from_frame: FrameIndex = field(default=0, metadata=_help("first relabelled frame "
                                                             "(default: 0, the whole episode)"))
    op: Literal["relabel"] = field(default="relabel", kw_only=True)

    def apply(self, ep: Episode, edits: Edits) -> None:
        if self.task not in TASK_INDEX:
            raise EditError(f"unknown task {self.task!r}; expected one of {', '.join(TASKS)}")
        _frame_in(ep, self.from_frame)
        kept = [r for r in edits.relabels if r[0] < self.from_frame]
        edits.relabels = kept + [[self.from_frame, self.task, TASK_INDEX[self.task]]]


@dataclass(frozen=True)
class MarkEnvironment:
    """mark the frame where the environment changes (or clear the mark)"""

    __pydantic_config__: ClassVar = STRICT
    frame: FrameIndex | None = field(default=None, metadata=_help("first frame in the new "
                                                                  "environment"))
    before: Environment = field(default="hallway", metadata=_help("the environment before it"))
    after: Environment = field(default="classroom", metadata=_help("the environment from it on"))
    clear: bool = field(default=False, metadata=_help("remove the mark"))
    op: Literal["mark-env"] = field(default="mark-env", kw_only=True)

    def apply(self, ep: Episode, edits: Edits) -> None:
        if self.clear == (self.frame is not None):
            raise EditError("give either a frame or clear")
        if self.frame is not None:
            _frame_in(ep, self.frame)
        edits.env_change = None if self.clear else {
            "frame": self.frame, "before": self.before, "after": self.after}


@dataclass(frozen=True)
class Delete:
    """soft-delete: training leaves it out, the file stays (restore undoes it)"""

    __pydantic_config__: ClassVar = STRICT
    deleted: ClassVar[bool] = True
    op: Literal["delete"] = field(default="delete", kw_only=True)

    def apply(self, _ep: Episode, edits: Edits) -> None:
        edits.deleted = self.deleted


@dataclass(frozen=True)
class Restore(Delete):
    """undo a delete"""

    deleted: ClassVar[bool] = False
    op: Literal["restore"] = field(default="restore", kw_only=True)


@dataclass(frozen=True)
class Notes:
    """set the episode's notes (what happened, why it is kept)"""

    __pydantic_config__: ClassVar = STRICT
    text: Annotated[str, Field(max_length=MAX_NOTES_CHARS)] = field(metadata=_help("the notes"))
    op: Literal["notes"] = field(default="notes", kw_only=True)

    def apply(self, _ep: Episode, edits: Edits) -> None:
        if len(self.text) > MAX_NOTES_CHARS:
            raise EditError(f"notes are limited to {MAX_NOTES_CHARS} characters")
        edits.notes = self.text


OPERATIONS: tuple[type, ...] = (Trim, Relabel, MarkEnvironment, Delete, Restore, Notes)
Operation = Annotated[Union[OPERATIONS], Field(discriminator="op")]  # noqa: UP007


def op_name(cls: type) -> str:
    """The operation's name on the wire and on the command line (`trim`, `mark-env`)."""
    return cls.__dataclass_fields__["op"].default
