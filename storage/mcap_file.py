"""Writing one episode's MCAP file, synchronously. The recorder thread, crash recovery and
export all write through this, so every file has the same channels and schemas."""

from __future__ import annotations

import dataclasses
import math
from typing import BinaryIO

import orjson
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap_protobuf.schema import build_file_descriptor_set

from storage.mcap_writer import ChunkedWriter
from storage.schema import (
    JSON_SCHEMAS,
    METADATA_END,
    METADATA_EPISODE,
    TOPIC_DART,
    TOPIC_ENVIRONMENT,
    TOPIC_EXECUTED,
    TOPIC_IMAGE,
    TOPIC_INTERVENTION,
    TOPIC_LABEL,
    TOPIC_POLICY,
    TOPIC_POSE,
    TOPIC_TASK,
    EpisodeEnd,
    EpisodeMeta,
    FrameRecord,
)

PROFILE = "smil"
_DATA_FIELD = 2  # CompressedImage.data's field number (checked at import below)
assert CompressedImage.DESCRIPTOR.fields_by_name["data"].number == _DATA_FIELD


def _varint(n: int) -> bytes:
    out = bytearray()
    while n > 0x7F:
        out.append(n & 0x7F | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def image_prefix(img: CompressedImage, jpeg_size: int) -> bytes:
    """The image message without its data, then the data field's tag and length: protobuf
    messages are concatenations of fields, so prefix + jpeg is the full message and the
    JPEG is never copied to serialise it."""
    return img.SerializeToString() + bytes([_DATA_FIELD << 3 | 2]) + _varint(jpeg_size)


class EpisodeFile:
    """An open MCAP episode: `write(frame)`, `flush()` (closes the chunk so it is on disk,
    as far as the OS is concerned), `finish(end)`. JPEG does not compress, so chunks are
    stored uncompressed (see `storage.mcap_writer`)."""

    def __init__(self, stream: BinaryIO, meta: EpisodeMeta, writeback: bool = False):
        self.stream = stream
        self.meta = meta
        self.frames = 0
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        # [first, end) of the autonomous frames written, by who drove: the policy, the person
        self._spans: dict[bool, list[list[int]]] = {False: [], True: []}
        # writeback: a recorder's file starts going to disk chunk by chunk, not at the fsync
        w = self._w = ChunkedWriter(stream, writeback=writeback)
        w.start(profile=PROFILE, library="smil-studio")
        self._ch: dict[str, int] = {}
        for topic, cls in ((TOPIC_IMAGE, CompressedImage), (TOPIC_POSE, PoseInFrame)):
            sid = w.register_schema(cls.DESCRIPTOR.full_name, "protobuf",
                                    build_file_descriptor_set(cls).SerializeToString())
            self._ch[topic] = w.register_channel(topic, "protobuf", sid)
        schema_ids: dict[str, int] = {}
        for topic, (name, data) in JSON_SCHEMAS.items():
            if name not in schema_ids:
                schema_ids[name] = w.register_schema(name, "jsonschema", data)
            self._ch[topic] = w.register_channel(topic, "json", schema_ids[name])
        w.add_metadata(METADATA_EPISODE, meta.to_metadata())
        self._img = CompressedImage(frame_id="camera", format="jpeg")
        self._pose = PoseInFrame(frame_id="map")

    def write(self, f: FrameRecord) -> None:
        """Every message of the frame carries the frame's log_time and its index as the MCAP
        sequence. A log_time that does not increase (a clock step back) is moved just past
        the previous frame's, so two frames never share one and merge when read."""
        t = f.time_ns
        if self.last_ns is not None and t <= self.last_ns:
            t = self.last_ns + 1
        seq = self.frames
        add = self._w.add_message
        self._img.timestamp.FromNanoseconds(t if f.capture_ns is None else f.capture_ns)
        add(self._ch[TOPIC_IMAGE], t, image_prefix(self._img, len(f.jpeg)), f.jpeg, sequence=seq)
        p = self._pose
        p.timestamp.FromNanoseconds(t)
        p.pose.position.x, p.pose.position.y = f.pose[0], f.pose[1]
        p.pose.orientation.z, p.pose.orientation.w = math.sin(f.pose[2] / 2), math.cos(f.pose[2] / 2)
        add(self._ch[TOPIC_POSE], t, p.SerializeToString(), sequence=seq)
        add(self._ch[TOPIC_LABEL], t, orjson.dumps(f.label), sequence=seq)
        add(self._ch[TOPIC_EXECUTED], t, orjson.dumps(f.executed), sequence=seq)
        add(self._ch[TOPIC_TASK], t, b'{"task":"%s","index":%d}' % (f.task.encode(), f.task_index),
            sequence=seq)
        add(self._ch[TOPIC_ENVIRONMENT], t, b'{"label":"%s"}' % f.environment.encode(), sequence=seq)
        if f.dart is not None:
            add(self._ch[TOPIC_DART], t, orjson.dumps(f.dart), sequence=seq)
        if f.policy is not None:
            add(self._ch[TOPIC_POLICY], t, orjson.dumps(f.policy), sequence=seq)
        if f.intervention is not None:
            add(self._ch[TOPIC_INTERVENTION], t,
                b'{"active":true}' if f.intervention else b'{"active":false}', sequence=seq)
            spans = self._spans[f.intervention]
            if spans and spans[-1][1] == seq:
                spans[-1][1] = seq + 1
            else:
                spans.append([seq, seq + 1])
        self.frames += 1
        if self.first_ns is None:
            self.first_ns = t
        self.last_ns = t

    def flush(self) -> None:
        self._w.flush()

    def duration_s(self, period_s: float = 0.0) -> float:
        if self.first_ns is None:
            return 0.0
        return (self.last_ns - self.first_ns) / 1e9 + period_s

    def finish(self, end: EpisodeEnd) -> EpisodeEnd:
        """Write the end record, with what this file counted of autonomy filled in."""
        end = dataclasses.replace(end, policy_spans=tuple(map(tuple, self._spans[False])),
                                  intervention_spans=tuple(map(tuple, self._spans[True])))
        self._w.add_metadata(METADATA_END, end.to_metadata())
        self._w.finish()
        self.stream.flush()
        return end
