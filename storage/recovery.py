"""Salvaging unfinished recordings (`<id>.mcap.part` left by a crash or a kill).

Read records up to the last complete one, keep the frames that have all their messages,
rewrite them as a finished file beside the original, verify the rewrite by reading it
back, and only then rename it into place and remove the `.part` file.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata
from mcap.stream_reader import StreamReader

from errors import SmilError
from storage.mcap_file import EpisodeFile
from storage.reader import EpisodeReader, IncompleteFrame, decode_frame
from storage.recorder import PART_SUFFIX
from storage.schema import METADATA_EPISODE, EpisodeEnd, EpisodeMeta

INTERRUPTED = "interrupted"


class RecoveryError(SmilError, ValueError):
    pass


@dataclass(frozen=True)
class Recovered:
    path: Path
    meta: EpisodeMeta
    end: EpisodeEnd
    file_size: int


@contextmanager
def claimed(part: Path) -> Iterator[bool]:
    """True while this process holds `part`'s lock: a leftover nobody writes. False when a
    live recorder holds it (in another process, or in this one) or another opener got it
    first and has salvaged it away."""
    try:
        f = open(part, "rb")  # noqa: SIM115 - closed below
    except FileNotFoundError:
        yield False
        return
    try:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:  # still the file at that name (not one salvaged and removed meanwhile)?
            same = os.stat(part).st_ino == os.fstat(f.fileno()).st_ino
        except FileNotFoundError:
            same = False
        yield same
    finally:
        f.close()


def salvage(part: Path, period_s: float = 0.05) -> Recovered:
    """Turn one `.part` file into a finished `<id>.mcap`; raises RecoveryError if nothing
    usable is in it (the original is then left where it is)."""
    part = Path(part)
    meta, frames = _read_complete(part)
    if meta is None:
        raise RecoveryError(f"{part}: no episode metadata: not a recording of ours")
    final = part.with_name(part.name[: -len(PART_SUFFIX)] + ".mcap")
    tmp = part.with_name(part.name + ".recovering")
    duration = (frames[-1].time_ns - frames[0].time_ns) / 1e9 + period_s if frames else 0.0
    end = EpisodeEnd(len(frames), 0, duration, INTERRUPTED, recovered=True)
    try:
        with open(tmp, "wb") as f:
            out = EpisodeFile(f, meta)
            for fr in frames:
                out.write(fr)
            end = out.finish(end)
            f.flush()
            os.fsync(f.fileno())
        with EpisodeReader(tmp) as check:  # verify before anything is removed
            if len(check) != len(frames):
                raise RecoveryError(f"{part}: rewrite holds {len(check)} frames, expected {len(frames)}")
    except BaseException:  # a full disk, say: the .part file stays, the half rewrite goes
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, final)
    part.unlink()
    return Recovered(final, meta, end, final.stat().st_size)


def _read_complete(part: Path):
    """The episode metadata and every complete frame before the damage."""
    meta: EpisodeMeta | None = None
    channels: dict[int, str] = {}
    groups: list[tuple[int, dict[str, bytes]]] = []  # (log_time, topic -> data), file order
    with open(part, "rb") as f:
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, Message):
                    topic = channels[rec.channel_id]
                    # a frame's messages are written together with one log_time; a new
                    # time, or a topic again, is the next frame
                    if not groups or groups[-1][0] != rec.log_time or topic in groups[-1][1]:
                        groups.append((rec.log_time, {}))
                    groups[-1][1][topic] = rec.data
                elif isinstance(rec, Metadata) and rec.name == METADATA_EPISODE:
                    meta = EpisodeMeta.from_metadata(rec.metadata)
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
        except (McapError, EOFError, ValueError, KeyError, OSError):
            pass  # the damaged tail: everything before it is kept
    frames = []
    for i, (t, parts) in enumerate(groups):
        try:
            frames.append(decode_frame(parts, len(frames), t, groups[0][0]))
        except IncompleteFrame:
            if i != len(groups) - 1:  # only the last frame may be cut short
                raise RecoveryError(f"{part}: frame at {t} is incomplete") from None
    return meta, frames
