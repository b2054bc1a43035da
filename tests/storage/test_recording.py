"""Recording: every channel round-trips, the file is plain MCAP with Foxglove schemas,
the caller never waits, drops are counted."""

import json
import threading

import pytest
from mcap.reader import make_reader

from storage.reader import EpisodeReader
from storage.schema import PER_FRAME_TOPICS, TOPIC_DART, TOPIC_IMAGE, TOPIC_POSE
from tests.storage.helpers import frame, meta, record


@pytest.fixture
def data(data_on_both):
    """A finished recording's row (its frames, drops, spans) on SQLite and on PostgreSQL."""
    return data_on_both

def test_every_channel_round_trips(data):
    ep = record(data, n=40)
    assert ep.frames == 40 and ep.dropped == 0 and ep.outcome == "success"
    with data.open_episode(ep.id) as view:
        frames = list(view.frames())
    assert len(frames) == 40
    for i, f in enumerate(frames):
        want = frame(i, dart=(i == 0))
        assert f.index == i and f.time_ns == want.time_ns
        assert f.jpeg == want.jpeg
        assert f.label == want.label and f.executed == want.executed
        assert (f.task, f.task_index, f.environment) == (want.task, want.task_index, want.environment)
        assert all(abs(a - b) < 1e-9 for a, b in zip(f.pose, want.pose))
        assert f.dart == want.dart
        assert abs(f.t - i * 0.05) < 1e-9


def test_file_opens_with_the_plain_mcap_reader_and_foxglove_schemas(data):
    ep = record(data, n=10)
    with open(data.path_of(ep), "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        by_topic = {c.topic: c for c in summary.channels.values()}
        assert set(PER_FRAME_TOPICS) | {TOPIC_DART} <= set(by_topic)
        assert summary.schemas[by_topic[TOPIC_IMAGE].schema_id].name == "foxglove.CompressedImage"
        assert summary.schemas[by_topic[TOPIC_POSE].schema_id].name == "foxglove.PoseInFrame"
        assert by_topic["/command/label"].message_encoding == "json"
        meta_rec = {m.name: m.metadata for m in reader.iter_metadata()}["episode"]
        assert {"id", "task", "mode", "robot", "map", "dart_iteration"} <= set(meta_rec)
        assert meta_rec["id"] == ep.id and meta_rec["task"] == "to_classroom"
        times: dict[int, set] = {}
        for _, channel, msg in reader.iter_messages():
            times.setdefault(msg.log_time, set()).add(channel.topic)
            if channel.message_encoding == "json":
                json.loads(msg.data)
    assert len(times) == 10
    assert all(set(PER_FRAME_TOPICS) <= topics for topics in times.values())


def test_file_is_part_while_recording_and_renamed_when_finished(data):
    rec = data.start_recording(meta(data))
    rec.put(frame(0))
    assert rec.part_path.exists() and not rec.final_path.exists()
    ep = data.finish_recording(rec)
    assert not rec.part_path.exists() and data.path_of(ep) == rec.final_path


def test_a_full_queue_drops_frames_counts_them_and_never_blocks(data):
    rec = data.start_recording(meta(data), queue_frames=2)
    release = threading.Event()
    real_write = rec._file.write

    def slow_write(f):  # a stalled disk
        release.wait(5)
        real_write(f)

    rec._file.write = slow_write
    accepted = [rec.put(frame(i)) for i in range(8)]  # returns at once, never waits
    release.set()
    ep = data.finish_recording(rec)
    assert accepted.count(False) == rec.dropped > 0
    assert ep.dropped == rec.dropped and ep.frames == 8 - rec.dropped
    assert data.catalog.episode(ep.id).dropped == rec.dropped


def test_frame_i_reads_directly(data):
    ep = record(data, n=300, flush_interval_s=0.2)
    with EpisodeReader(data.path_of(ep)) as r:
        assert len(r) == 300
        all_frames = list(r.frames())
        for i in (0, 1, 137, 299):
            assert r.frame(i) == all_frames[i]


def test_a_writer_that_fails_does_not_hang_finish(data):
    rec = data.start_recording(meta(data), queue_frames=4)

    def broken(_frame):
        raise OSError("disk on fire")

    rec._file.write = broken
    for i in range(20):  # the writer dies on the first; the queue fills; nothing blocks
        rec.put(frame(i))
    with pytest.raises(RuntimeError, match="disk on fire"):
        rec.finish()
    assert rec.part_path.exists()  # left for recovery
