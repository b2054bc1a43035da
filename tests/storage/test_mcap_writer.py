"""The lean MCAP writer produces files that mcap's own readers take as the reference
writer's: same messages, valid CRCs, chunk and message indexes that seek correctly."""

import io

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader

from storage.mcap_file import image_prefix
from storage.mcap_writer import ChunkedWriter


def _write(chunk_bytes: int) -> bytes:
    buf = io.BytesIO()
    w = ChunkedWriter(buf, chunk_bytes=chunk_bytes)
    w.start(profile="test", library="t")
    s = w.register_schema("blob", "jsonschema", b"{}")
    a = w.register_channel("/a", "json", s)
    b = w.register_channel("/b", "raw", 0)
    w.add_metadata("episode", {"id": "x"})
    for i in range(50):
        w.add_message(a, 1000 + i, b'{"i":%d}' % i)
        w.add_message(b, 1000 + i, b"head-", bytes([i]) * (100 + i))  # two parts, one message
        if i == 20:
            w.flush()
    w.finish()
    return buf.getvalue()


def test_messages_read_back_in_order_through_the_index_and_the_stream():
    data = _write(chunk_bytes=2000)
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    summary = reader.get_summary()
    assert summary.statistics.message_count == 100
    assert summary.statistics.channel_message_counts == {1: 50, 2: 50}
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count > 3  # size and flush
    got = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
    want = []
    for i in range(50):
        want += [("/a", 1000 + i, b'{"i":%d}' % i), ("/b", 1000 + i, b"head-" + bytes([i]) * (100 + i))]
    assert got == want
    assert [m.data for _, _, m in reader.iter_messages(topics=["/b"], starting_at=1040)] == \
        [b"head-" + bytes([i]) * (100 + i) for i in range(40, 50)]
    assert reader.get_header().profile == "test"
    assert [m.metadata for m in reader.iter_metadata()] == [{"id": "x"}]


def test_message_indexes_point_at_their_messages():
    data = _write(chunk_bytes=2000)
    records = list(StreamReader(io.BytesIO(data), skip_magic=False, validate_crcs=True,
                                emit_chunks=True).records)
    chunks = [r for r in records if isinstance(r, Chunk)]
    indexes = [r for r in records if isinstance(r, MessageIndex)]
    assert chunks and len(indexes) == 2 * len(chunks)
    first = chunks[0].data
    for log_time, offset in indexes[1].records:  # channel /b of the first chunk
        assert first[offset] == 0x05  # a message record starts there
        assert int.from_bytes(first[offset + 15:offset + 23], "little") == log_time


def test_image_prefix_plus_jpeg_is_the_protobuf_message():
    jpeg = bytes(range(256)) * 90  # long enough for a multi-byte length
    img = CompressedImage(frame_id="camera", format="jpeg")
    img.timestamp.FromNanoseconds(123_456_789_000)
    parsed = CompressedImage.FromString(image_prefix(img, len(jpeg)) + jpeg)
    img.data = jpeg
    assert parsed == img
