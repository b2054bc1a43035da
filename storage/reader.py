"""Reading episodes: aligned frames in order, or frame i directly.

Frame i is found through the file's own index: the chunk indexes in the summary and the
camera channel's message-index records give every frame's log_time and chunk, so reading
one frame reads one chunk, not the file.
"""

from __future__ import annotations

import bisect
import io
import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import orjson
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import MessageIndex
from mcap.writer import MCAP0_MAGIC as MAGIC  # the file's first and last 8 bytes

from errors import SmilError
from storage.schema import (
    METADATA_END,
    METADATA_EPISODE,
    PER_FRAME_TOPICS,
    TOPIC_DART,
    TOPIC_ENVIRONMENT,
    TOPIC_EXECUTED,
    TOPIC_IMAGE,
    TOPIC_INTERVENTION,
    TOPIC_LABEL,
    TOPIC_POLICY,
    TOPIC_POSE,
    TOPIC_TASK,
    Command,
    DartNoise,
    EpisodeEnd,
    EpisodeMeta,
    FrameRecord,
)


class EpisodeFileError(SmilError, ValueError):
    """A file that is not a usable episode, with the file's name and the problem."""

    def __init__(self, path: Path | str, problem: str):
        self.path, self.problem = Path(path), problem
        super().__init__(f"{path}: {problem}")


@dataclass(frozen=True, slots=True, kw_only=True)
class Frame(FrameRecord):
    """A recorded frame as read back: the record (which the writer takes as it is, to
    rewrite or export a file), its position and its time in the episode."""

    index: int  # position in the recorded episode (before trimming)
    t: float  # seconds since the episode's first frame


class EpisodeReader:
    """An open, finished episode file. Raises EpisodeFileError for truncated files, other
    formats and missing channels."""

    def __init__(self, path: Path | str):
        self.path = Path(path)
        try:
            self._f = open(self.path, "rb")  # noqa: SIM115 - closed in close()
        except OSError as e:
            raise EpisodeFileError(path, f"cannot open: {e.strerror}") from None
        try:
            self._open()
        except EpisodeFileError:
            self._f.close()
            raise
        except (McapError, EOFError, ValueError, KeyError, OSError) as e:
            self._f.close()
            raise EpisodeFileError(path, f"unreadable MCAP ({type(e).__name__}: {e})") from None

    def _open(self) -> None:
        head = self._f.read(len(MAGIC))
        if len(head) == 0:
            raise EpisodeFileError(self.path, "empty file")
        if head != MAGIC:
            raise EpisodeFileError(self.path, "not an MCAP file")
        self._f.seek(-len(MAGIC), io.SEEK_END)
        if self._f.read(len(MAGIC)) != MAGIC:
            raise EpisodeFileError(self.path, "truncated: the file does not end with the MCAP "
                                              "footer (an unfinished recording is salvaged by "
                                              "opening its data folder)")
        self._f.seek(0)
        self._reader = SeekingReader(self._f)
        summary = self._reader.get_summary()
        if summary is None:
            raise EpisodeFileError(self.path, "no summary section")
        self._summary = summary
        topics = {c.topic: c for c in summary.channels.values()}
        missing = [t for t in PER_FRAME_TOPICS if t not in topics]
        if missing:
            raise EpisodeFileError(self.path, f"missing channels: {', '.join(missing)}")
        image_channel = topics[TOPIC_IMAGE]
        schema = summary.schemas.get(image_channel.schema_id)
        if schema is None or schema.name != "foxglove.CompressedImage":
            raise EpisodeFileError(self.path, f"{TOPIC_IMAGE} is not foxglove.CompressedImage")
        meta = {m.name: m.metadata for m in self._reader.iter_metadata()}
        if METADATA_EPISODE not in meta:
            raise EpisodeFileError(self.path, "no 'episode' metadata record")
        self.meta = EpisodeMeta.from_metadata(meta[METADATA_EPISODE])
        self.end = EpisodeEnd.from_metadata(meta[METADATA_END]) if METADATA_END in meta else None
        self._times = self._frame_times(image_channel.id)

    def _frame_times(self, channel_id: int) -> list[int]:
        """log_time of every frame, from the message-index records (no chunk is read)."""
        times: list[int] = []
        for ci in sorted(self._summary.chunk_indexes, key=lambda c: c.message_start_time):
            offset = ci.message_index_offsets.get(channel_id)
            if offset is None:
                continue
            self._f.seek(offset + 1 + 8)  # opcode, record length
            times += [t for t, _ in MessageIndex.read(ReadDataStream(self._f)).records]
        times.sort()
        return times

    def __len__(self) -> int:
        return len(self._times)

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> EpisodeReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def frames(self, start: int = 0, end: int | None = None) -> Iterator[Frame]:
        """Frames start..end-1 (recorded indices) in order."""
        end = len(self._times) if end is None else min(end, len(self._times))
        if start >= end:
            return
        t0, t_end = self._times[start], self._times[end - 1]
        yield from self._assemble(self._reader.iter_messages(
            starting_at=t0, ending_before=t_end + 1, log_time_order=True), start)

    def positions(self) -> list[tuple[float, float]]:
        """Every recorded frame's position (x, y in m: the map's frame in the simulator, the
        odometry's on a real robot), reading only the pose channel."""
        out = []
        try:
            for _, _, msg in self._reader.iter_messages(topics=[TOPIC_POSE], log_time_order=True):
                p = PoseInFrame.FromString(msg.data).pose.position
                out.append((p.x, p.y))
        except (McapError, EOFError, ValueError) as e:
            raise EpisodeFileError(self.path, str(e)) from None
        return out

    def series(self) -> dict[str, list]:
        """Per recorded frame, without decoding any image: `t` (s), label and executed
        `steering` / `throttle`, `task_index`, `environment` (as recorded)."""
        n = len(self._times)
        row: dict[tuple[int, int], int] = {}  # (log_time, k-th frame at that time) -> index
        for i, t in enumerate(self._times):
            row[(t, i - bisect.bisect_left(self._times, t))] = i
        seen: dict[tuple[str, int], int] = {}  # (topic, log_time) -> messages so far
        out: dict[str, list] = {k: [0.0] * n for k in (
            "label_steering", "label_throttle", "executed_steering", "executed_throttle")}
        out["task_index"] = [0] * n
        out["environment"] = [""] * n
        t0 = self._times[0] if n else 0
        out["t"] = [(t - t0) / 1e9 for t in self._times]
        topics = [TOPIC_LABEL, TOPIC_EXECUTED, TOPIC_TASK, TOPIC_ENVIRONMENT]
        try:
            for _, channel, msg in self._reader.iter_messages(topics=topics, log_time_order=True):
                k = seen.get((channel.topic, msg.log_time), 0)
                seen[(channel.topic, msg.log_time)] = k + 1
                i = row.get((msg.log_time, k))
                if i is None:
                    continue
                d = orjson.loads(msg.data)
                if channel.topic == TOPIC_TASK:
                    out["task_index"][i] = d["index"]
                elif channel.topic == TOPIC_ENVIRONMENT:
                    out["environment"][i] = d["label"]
                else:
                    kind = "label" if channel.topic == TOPIC_LABEL else "executed"
                    out[f"{kind}_steering"][i] = d["steering"]
                    out[f"{kind}_throttle"][i] = d["throttle"]
        except (McapError, EOFError, ValueError, KeyError) as e:
            raise EpisodeFileError(self.path, str(e)) from None
        return out

    def frame(self, i: int) -> Frame:
        if not 0 <= i < len(self._times):
            raise IndexError(f"frame {i} out of range: the episode has {len(self._times)}")
        t = self._times[i]
        first = bisect.bisect_left(self._times, t)  # earlier frames at the same time (old files)
        frames = self._assemble(self._reader.iter_messages(starting_at=t, ending_before=t + 1,
                                                           log_time_order=True), first)
        return next(itertools.islice(frames, i - first, None))

    def _assemble(self, messages, first_index: int) -> Iterator[Frame]:
        """Frames from messages in log-time order. A frame's messages share its log_time; a
        topic seen twice at one log_time starts the next frame (files written before log_time
        was the tick's time could give two frames the camera's one capture time)."""
        t0 = self._times[0]
        parts: dict[str, bytes] = {}
        current: int | None = None
        index = first_index
        for _, channel, msg in messages:
            if current is not None and (msg.log_time != current or channel.topic in parts):
                if TOPIC_IMAGE in parts:
                    yield self._decode(parts, index, current, t0)
                    index += 1
                parts = {}
            current = msg.log_time
            parts[channel.topic] = msg.data
        if current is not None and TOPIC_IMAGE in parts:
            yield self._decode(parts, index, current, t0)

    def _decode(self, parts, index, time_ns, t0) -> Frame:
        try:
            return decode_frame(parts, index, time_ns, t0)
        except IncompleteFrame as e:
            raise EpisodeFileError(self.path, str(e)) from None


class IncompleteFrame(SmilError, ValueError):
    pass


def decode_frame(parts: dict[str, bytes], index: int, time_ns: int, t0: int) -> Frame:
    """One frame from its messages' payloads, keyed by topic."""
    missing = [t for t in PER_FRAME_TOPICS if t not in parts]
    if missing:
        raise IncompleteFrame(f"frame {index} lacks {', '.join(missing)}")
    img = CompressedImage.FromString(parts[TOPIC_IMAGE])
    pose = PoseInFrame.FromString(parts[TOPIC_POSE]).pose
    yaw = 2.0 * math.atan2(pose.orientation.z, pose.orientation.w)
    task = orjson.loads(parts[TOPIC_TASK])
    dart = None
    if TOPIC_DART in parts:
        d = orjson.loads(parts[TOPIC_DART])
        dart = DartNoise(d["iteration"], d["alpha"], tuple(tuple(r) for r in d["sigma"]))
    policy = Command(**orjson.loads(parts[TOPIC_POLICY])) if TOPIC_POLICY in parts else None
    intervention = (orjson.loads(parts[TOPIC_INTERVENTION])["active"]
                    if TOPIC_INTERVENTION in parts else None)  # files before the channel: None
    return Frame(index=index, time_ns=time_ns, t=(time_ns - t0) / 1e9, jpeg=img.data,
                 label=Command(**orjson.loads(parts[TOPIC_LABEL])),
                 executed=Command(**orjson.loads(parts[TOPIC_EXECUTED])),
                 task=task["task"], task_index=task["index"],
                 environment=orjson.loads(parts[TOPIC_ENVIRONMENT])["label"],
                 pose=(pose.position.x, pose.position.y, yaw), dart=dart,
                 capture_ns=img.timestamp.ToNanoseconds(), policy=policy,
                 intervention=intervention)
