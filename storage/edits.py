"""What a user decided about an episode, applied to its frames: trim, relabels, the
environment mark. Kept in the catalog and, so a rebuilt catalog loses nothing, in a small
`<id>.edits.json` beside the MCAP file (the recording itself is never rewritten)."""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Protocol

from storage.models import Episode
from storage.reader import Frame


@dataclass
class Edits:
    trim_start: int = 0
    trim_end: int | None = None
    relabels: list[list] = field(default_factory=list)  # [[from_frame, task, task_index]]
    env_change: dict | None = None  # {"frame", "before", "after"}
    deleted: bool = False
    deleted_at: str | None = None  # ISO 8601, UTC
    notes: str = ""

    def used_range(self, frames: int) -> tuple[int, int]:
        end = frames if self.trim_end is None else min(self.trim_end, frames)
        return max(0, self.trim_start), end

    def apply(self, frame: Frame) -> Frame:
        """The frame as training sees it: relabelled task, marked environment."""
        changes = {}
        for start, task, index in sorted(self.relabels):
            if frame.index >= start:
                changes["task"], changes["task_index"] = task, index
        if self.env_change:
            key = "after" if frame.index >= self.env_change["frame"] else "before"
            changes["environment"] = self.env_change[key]
        return dataclasses.replace(frame, **changes) if changes else frame

    def apply_to_series(self, series: dict[str, list]) -> dict[str, list]:
        """`EpisodeReader.series()` with the relabels and the environment mark applied."""
        n = len(series["t"])
        tasks = list(series["task_index"])
        for start, _task, index in sorted(self.relabels):
            tasks[start:] = [index] * max(0, n - start)
        env = list(series["environment"])
        if self.env_change:
            k = self.env_change["frame"]
            env = [self.env_change["before"]] * k + [self.env_change["after"]] * max(0, n - k)
        return series | {"task_index": tasks, "environment": env}

    def task_counts(self, recorded_task: str, start: int, end: int) -> dict[str, int]:
        """Frames per task in [start, end), relabels applied as `apply` does."""
        cuts = [(0, recorded_task)] + [(f, task) for f, task, _ in sorted(self.relabels)]
        counts: dict[str, int] = {}
        for i, (f, task) in enumerate(cuts):
            nxt = cuts[i + 1][0] if i + 1 < len(cuts) else end
            n = min(nxt, end) - max(f, start)
            if n > 0:
                counts[task] = counts.get(task, 0) + n
        return counts

    def task_from_start(self) -> tuple[str, int] | None:
        """The relabelled task of frame 0, if the whole episode was relabelled."""
        first = [r for r in self.relabels if r[0] == 0]
        return (first[-1][1], first[-1][2]) if first else None

    def is_default(self) -> bool:
        return self == Edits()

    # The one mapping between the catalog row and these edits: the row has a column of the
    # same name for every field (the sidecar is `asdict`, the API is the row).
    @classmethod
    def of_row(cls, ep: Episode) -> Edits:
        values = {f.name: getattr(ep, f.name) for f in dataclasses.fields(cls)}
        values["relabels"] = [list(r) for r in ep.relabels]
        values["deleted_at"] = ep.deleted_at.isoformat() if ep.deleted_at else None
        return cls(**values)

    def onto_row(self, ep: Episode) -> Episode:
        """Write these edits into the row; a relabel from frame 0 is the episode's task."""
        for f in dataclasses.fields(self):
            setattr(ep, f.name, getattr(self, f.name))
        ep.relabels = [list(r) for r in self.relabels]
        ep.deleted_at = datetime.fromisoformat(self.deleted_at) if self.deleted_at else None
        first = self.task_from_start()
        if first is not None:
            ep.task, ep.task_index = first
        return ep


class Change(Protocol):
    """One edit (see `app.episode_ops`): checks itself against the episode, then changes
    the edits; `DataDir.edit` applies several at once."""

    def apply(self, ep: Episode, edits: Edits) -> None: ...


def sidecar_path(mcap_path: Path) -> Path:
    return Path(mcap_path).with_suffix(".edits.json")


def load_edits(mcap_path: Path) -> Edits:
    p = sidecar_path(mcap_path)
    if not p.exists():
        return Edits()
    return Edits(**json.loads(p.read_text()))


def save_edits(mcap_path: Path, edits: Edits) -> None:
    p = sidecar_path(mcap_path)
    if edits.is_default():
        p.unlink(missing_ok=True)
        return
    tmp = p.with_suffix(".tmp")
    tmp.write_text(json.dumps(dataclasses.asdict(edits)))
    os.replace(tmp, p)
