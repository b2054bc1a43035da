"""A lean MCAP writer for a recorder's traffic: a few channels, many messages a second, one
large payload per frame (the JPEG), uncompressed chunks.

Why not `mcap.writer.Writer`: it builds every message as an object, copies each payload
four to five times (into a BytesIO, out of it, into the chunk record, out again, to the
file) and spends ~10 µs of Python per message, which held the recorder to a third of the
disk's speed. Here a message record is one `struct.pack` of its header plus references to
the caller's buffers: a chunk is written with a single `writelines`, the payload is never
copied in Python. The records are standard MCAP (the spec's layout byte for byte); the rare
ones (header, schemas, channels, metadata, indexes, summary) are written with `mcap`'s own
record classes, so only the hot path is ours. Files carry chunk indexes, message indexes,
statistics and summary offsets, like those of the reference writer.

The chunk CRC uses zlib-ng's crc32 (same polynomial as zlib's, ~13x faster here): with
zlib's it alone cost a third of the recorder's time. A second I/O thread was tried and was
slower: the GIL hand-offs between two Python threads cost more than the overlap gained.
"""

from __future__ import annotations

import os
import struct
from collections import defaultdict
from typing import BinaryIO

try:
    from zlib_ng.zlib_ng import crc32
except ImportError:  # a platform without zlib-ng wheels: the same CRC, slower
    from zlib import crc32

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC as MAGIC  # the file's first and last 8 bytes

_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
_CHUNK = struct.Struct("<BQQQQIIQ")  # opcode, length, start, end, size, crc, "" (len 0), records
_CHUNK_FIELDS = 8 + 8 + 8 + 4 + 4 + 8


class ChunkedWriter:
    """`start()`, `register_schema`, `register_channel`, `add_metadata`, then
    `add_message(channel, log_time, *parts)` (the message's data is the parts concatenated,
    so a prefix and a large payload need not be joined), `flush()` to close the open chunk,
    `finish()` to write the summary. Schemas and channels are written in the data section
    before the first chunk and repeated in the summary."""

    def __init__(self, stream: BinaryIO, chunk_bytes: int = 4 * 1024 * 1024,
                 writeback: bool = False):
        self.stream = stream
        self.chunk_bytes = chunk_bytes
        self.writeback = writeback
        self._pos = 0  # bytes handed to the stream
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._counts: dict[int, int] = defaultdict(int)  # messages per channel, closed chunks
        self._new_chunk()

    # -- records written rarely: mcap's classes ------------------------------------------
    def _write(self, data: bytes) -> None:
        self.stream.write(data)
        self._pos += len(data)

    def _write_record(self, record) -> int:
        """Write one record outside a chunk; returns its length."""
        b = RecordBuilder()
        record.write(b)
        data = b.end()
        self._write(data)
        return len(data)

    def start(self, profile: str = "", library: str = "") -> None:
        self._write(MAGIC)
        self._write_record(Header(profile=profile, library=library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self.flush()
        self._write_record(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id, metadata={})
        self._channels.append(channel)
        self.flush()
        self._write_record(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self.flush()
        offset = self._pos
        length = self._write_record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    # -- the hot path ---------------------------------------------------------------------
    def _new_chunk(self) -> None:
        self._parts: list[bytes] = []
        self._chunk_size = 0  # bytes of records in the open chunk
        self._chunk_start = 0
        self._chunk_end = 0
        self._index: dict[int, list[int]] = {}  # channel -> [log_time, offset, ...]

    def add_message(self, channel_id: int, log_time: int, *parts: bytes, sequence: int = 0) -> None:
        # Kept lean: statistics and time bounds are derived per chunk, not per message.
        size = 0
        for p in parts:
            size += len(p)
        header = _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIELDS + size, channel_id, sequence,
                               log_time, log_time)
        if self._chunk_size == 0:
            self._chunk_start = self._chunk_end = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        elif log_time > self._chunk_end:
            self._chunk_end = log_time
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index += (log_time, self._chunk_size)
        self._parts.append(header)
        self._parts.extend(parts)
        self._chunk_size += _MESSAGE.size + size
        if self._chunk_size >= self.chunk_bytes:
            self._close_chunk()

    def _close_chunk(self) -> None:
        if self._chunk_size == 0:
            return
        start, size = self._pos, self._chunk_size
        self._pos += _CHUNK.size + size
        offsets: dict[int, int] = {}
        indexes: list[bytes] = []
        for channel_id, flat in self._index.items():
            offsets[channel_id] = self._pos
            n = len(flat) // 2
            self._counts[channel_id] += n
            # a MessageIndex record: channel, byte length of (log_time, offset) pairs, pairs
            indexes.append(struct.pack(f"<BQHI{2 * n}Q", Opcode.MESSAGE_INDEX, 6 + 16 * n,
                                       channel_id, 16 * n, *flat))
            self._pos += len(indexes[-1])
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=start, chunk_length=_CHUNK.size + size,
            message_index_offsets=offsets, message_index_length=self._pos - start - _CHUNK.size - size,
            compression="", compressed_size=size, uncompressed_size=size))
        self._write_chunk((self._chunk_start, self._chunk_end), size, self._parts, indexes)
        if self.writeback and hasattr(os, "posix_fadvise"):
            # start write-back of this chunk without waiting for it (Linux does on
            # DONTNEED): the final fsync has little left, the page cache is not flooded
            os.posix_fadvise(self.stream.fileno(), start, self._pos - start, os.POSIX_FADV_DONTNEED)
        self._new_chunk()

    def _write_chunk(self, times: tuple[int, int], size: int, parts: list[bytes],
                     indexes: list[bytes]) -> None:
        crc = 0
        for p in parts:
            crc = crc32(p, crc)
        self.stream.write(_CHUNK.pack(Opcode.CHUNK, _CHUNK_FIELDS + size, *times, size, crc, 0, size))
        self.stream.write(b"".join(parts))  # one copy, one system call a chunk
        self.stream.writelines(indexes)
        self.stream.flush()

    def flush(self) -> None:
        """Close the open chunk (if any) and hand everything to the OS."""
        self._close_chunk()
        self.stream.flush()

    # -- the end --------------------------------------------------------------------------
    def finish(self) -> None:
        self._close_chunk()
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self._pos
        b = RecordBuilder()
        groups: list[SummaryOffset] = []

        def group(opcode: Opcode, records) -> None:
            begin = b.count
            for r in records:
                r.write(b)
            groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + begin,
                                        group_length=b.count - begin))

        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        chunks = self._chunk_indexes
        group(Opcode.STATISTICS, [Statistics(
            message_count=sum(self._counts.values()), schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0,
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=min((c.message_start_time for c in chunks), default=0),
            message_end_time=max((c.message_end_time for c in chunks), default=0),
            channel_message_counts=dict(self._counts))])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offsets_start = summary_start + b.count
        for g in groups:
            g.write(b)
        summary = b.end()
        crc = crc32(summary)
        crc = crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offsets_start), crc)
        self._write(summary)
        self._write_record(Footer(summary_start=summary_start, summary_offset_start=offsets_start,
                                  summary_crc=crc))
        self._write(MAGIC)
        self.stream.flush()
