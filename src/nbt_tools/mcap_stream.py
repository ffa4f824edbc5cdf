"""An MCAP writer whose per-message cost is two appends to a bytearray (for the recorder).

The ``mcap`` package's ``Writer`` builds a dataclass and about ten small writes per message
(about 5 us each here, a fifth of the recorder's Python time). Here a message record is one
``struct`` pack into the open chunk plus one entry of its channel's message index; chunks,
indexes, the summary section and the footer are the records of ``mcap.records``, in the
layout ``mcap.writer.Writer`` gives them (MCAP spec: chunked, message indexes, summary with
repeated schemas and channels, statistics, chunk and metadata indexes, summary offsets,
footer CRC). Schema and channel records go to the data section as they are added, before any
chunk that holds their messages, so a stream reader of a file cut short knows every channel.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from collections.abc import Callable
from typing import BinaryIO

import lz4.frame
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

__all__ = ["McapStream", "COMPRESSORS"]

COMPRESSORS: dict[str, Callable[[bytes], bytes] | None] = {
    "zstd": zstandard.compress, "lz4": lz4.frame.compress, "none": None}
"""Chunk compression by name ("none": stored uncompressed)."""
_MESSAGE = struct.Struct("<BQHIQQ")
"""Message record head: opcode, record length, channel id, sequence, log time, publish time."""
_MESSAGE_FIELDS_BYTES = 2 + 4 + 8 + 8
_CHUNK_HEAD = struct.Struct("<BQQQQI")
"""Chunk record head: opcode, record length, start time, end time, uncompressed size, CRC."""


class McapStream:
    """Writes one MCAP file to ``stream`` (opened for binary writing, position 0)."""

    def __init__(self, stream: BinaryIO, *, profile: str, library: str, compression: str,
                 chunk_bytes: int) -> None:
        self._stream = stream
        self._compression = compression
        self._compress = COMPRESSORS[compression]
        self._chunk_bytes = chunk_bytes
        self._offset = 0
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk = bytearray()
        self._index: defaultdict[int, list[int]] = defaultdict(list)
        """Per channel of the open chunk: log time, offset, log time, offset ..."""
        self._chunk_start = self._chunk_end = 0
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._stats = Statistics(message_count=0, schema_count=0, channel_count=0, attachment_count=0,
                                 metadata_count=0, chunk_count=0, message_start_time=0, message_end_time=0,
                                 channel_message_counts=defaultdict(int))
        self._write(MCAP0_MAGIC)
        self._write_records(Header(profile, library))

    def _write(self, data: bytes | bytearray) -> None:
        self._stream.write(data)
        self._offset += len(data)

    def _write_records(self, *records: McapRecord) -> int:
        """Write records at the current offset; return their length in bytes."""
        builder = RecordBuilder()
        for record in records:
            record.write(builder)
        data = builder.end()
        self._write(data)
        return len(data)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Add a schema; return its id."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._stats.schema_count += 1
        self._write_records(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        """Add a channel; return its id."""
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=metadata)
        self._channels.append(channel)
        self._stats.channel_count += 1
        self._write_records(channel)
        return channel.id

    def add_message(self, channel_id: int, log_time: int, publish_time: int, data: bytes) -> None:
        """Append a message record to the open chunk (closed once it exceeds ``chunk_bytes``)."""
        chunk = self._chunk
        if not chunk:
            self._chunk_start = self._chunk_end = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        elif log_time > self._chunk_end:
            self._chunk_end = log_time
        self._index[channel_id] += (log_time, len(chunk))
        chunk += _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIELDS_BYTES + len(data), channel_id, 0, log_time,
                               publish_time)
        chunk += data
        self._stats.channel_message_counts[channel_id] += 1
        if len(chunk) > self._chunk_bytes:
            self.close_chunk()

    def close_chunk(self) -> None:
        """Write the open chunk (compressed) and its message indexes; nothing if it is empty."""
        if not self._chunk:
            return
        raw = bytes(self._chunk)
        data = raw if self._compress is None else self._compress(raw)
        name = b"" if self._compress is None else self._compression.encode()
        chunk_offset = self._offset
        head = _CHUNK_HEAD.pack(Opcode.CHUNK, 8 + 8 + 8 + 4 + 4 + len(name) + 8 + len(data), self._chunk_start,
                                self._chunk_end, len(raw), zlib.crc32(raw))
        self._write(head + struct.pack(f"<I{len(name)}sQ", len(name), name, len(data)))
        self._write(data)
        chunk_length = self._offset - chunk_offset
        index_offset = self._offset
        index_offsets = {}
        for channel_id, entries in self._index.items():
            index_offsets[channel_id] = self._offset
            self._write(struct.pack(f"<BQHI{len(entries)}Q", Opcode.MESSAGE_INDEX, 2 + 4 + 8 * len(entries),
                                    channel_id, 8 * len(entries), *entries))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end, chunk_start_offset=chunk_offset,
            chunk_length=chunk_length, message_index_offsets=index_offsets,
            message_index_length=self._offset - index_offset, compression=name.decode(), compressed_size=len(data),
            uncompressed_size=len(raw)))
        stats = self._stats
        stats.message_start_time = (self._chunk_start if stats.chunk_count == 0
                                    else min(stats.message_start_time, self._chunk_start))
        stats.message_end_time = max(stats.message_end_time, self._chunk_end)
        stats.chunk_count += 1
        self._chunk = bytearray()
        self._index.clear()

    def add_metadata(self, name: str, metadata: dict[str, str]) -> None:
        """Add a metadata record (data section, indexed in the summary)."""
        self.close_chunk()
        offset = self._offset
        length = self._write_records(Metadata(name=name, metadata=metadata))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))
        self._stats.metadata_count += 1

    def finish(self) -> None:
        """Close the open chunk; write data end, summary section, footer and the closing magic."""
        self.close_chunk()
        self._stats.message_count = sum(self._stats.channel_message_counts.values())
        self._write_records(DataEnd(0))
        summary_start = self._offset
        summary = bytearray()
        offsets = []
        for opcode, records in ((Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels),
                                (Opcode.STATISTICS, [self._stats]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                                (Opcode.ATTACHMENT_INDEX, []), (Opcode.METADATA_INDEX, self._metadata_indexes)):
            builder = RecordBuilder()
            for record in records:
                record.write(builder)
            group = builder.end()
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(summary),
                                         group_length=len(group)))
            summary += group
        summary_offset_start = summary_start + len(summary)
        builder = RecordBuilder()
        for offset in offsets:
            offset.write(builder)
        summary += builder.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start),
                         zlib.crc32(summary))
        self._write(summary)
        self._write_records(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                                   summary_crc=crc))
        self._write(MCAP0_MAGIC)
