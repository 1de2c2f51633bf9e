"""An MCAP writer for many small messages: the mcap library's records, the messages packed in bulk.

:class:`mcap.writer.Writer` builds every message as a record object and
writes its six fields through six calls: ~6.4 µs of CPU a message here, a
tenth of a whole run's recorder for 137 000 messages. :class:`BulkWriter`
writes the same file (the same records in the same order, byte for byte,
``test_bag_mcapwrite.py``) for the options the twin uses (chunked,
every index, schemas and channels repeated in the summary, statistics,
summary offsets, chunk and summary CRCs, no data-section CRC) and takes a
batch of one channel's messages per call, each packed with one
``struct.pack``: ~1 µs a message. Every record but Message and Message
Index (the two per-message ones) is the library's own
(:mod:`mcap.records`), written with its own :class:`mcap.data_stream.RecordBuilder`.
"""
from __future__ import annotations

import struct
import zlib
from collections import defaultdict

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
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

__all__ = ["BulkWriter", "COMPRESSIONS", "MAGIC"]

#: The file's first and last 8 bytes.
MAGIC = b"\x89MCAP0\r\n"
#: Opcode, record length, channel id, sequence, log time, publish time.
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = _MESSAGE.size - 9  # the record's content before the data: 22 B


def _zstd(data: bytes) -> bytes:
    import zstandard  # mcap's own dependency for zstd chunks
    return zstandard.compress(data)


def _lz4(data: bytes) -> bytes:
    import lz4.frame  # mcap's own dependency for lz4 chunks
    return lz4.frame.compress(data)


#: Chunk compression name -> compressor (the name as the Chunk record stores it).
COMPRESSIONS = {"zstd": _zstd, "lz4": _lz4, "": None}


def _records(*records) -> bytes:
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return builder.end()


class BulkWriter:
    """Write an MCAP file to ``stream`` (``write`` and ``tell``), chunk by chunk.

    Parameters
    ----------
    stream : file-like
        Gets each finished chunk (with its message indexes) in one ``write``.
    chunk_size : int
        A chunk is finished once its uncompressed records exceed this [B].
    compression : {"zstd", "lz4", ""}
    """

    def __init__(self, stream, chunk_size: int = 1024 * 1024, compression: str = "zstd"):
        self._stream = stream
        self._chunk_size = int(chunk_size)
        self._compression = compression
        self._compress = COMPRESSIONS[compression]
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._stats = Statistics(attachment_count=0, channel_count=0, channel_message_counts=defaultdict(int),
                                 chunk_count=0, message_count=0, message_end_time=0, message_start_time=0,
                                 metadata_count=0, schema_count=0)
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._reset_chunk()

    def _reset_chunk(self):
        self._parts: list[bytes] = []
        self._size = 0
        self._messages = 0
        self._start = 0
        self._end = 0
        self._index: dict[int, list[int]] = {}  # channel -> [log time, offset, log time, offset, ...]

    def _append(self, data: bytes) -> None:
        self._parts.append(data)
        self._size += len(data)

    # ------------------------------------------------------------ the file
    def start(self, profile: str, library: str) -> None:
        self._stream.write(MAGIC + _records(Header(profile, library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas[schema.id] = schema
        self._stats.schema_count += 1
        self._append(_records(schema))
        self._maybe_finish_chunk()
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=dict(metadata))
        self._channels[channel.id] = channel
        self._stats.channel_count += 1
        self._append(_records(channel))
        self._maybe_finish_chunk()
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """One message (as :meth:`mcap.writer.Writer.add_message`)."""
        self.add_messages(channel_id, log_time, (data,), (publish_time,), sequence)

    def add_messages(self, channel_id: int, log_time: int, messages, publish_times, sequence: int = 0) -> None:
        """Messages of one channel sharing a log time [ns], each with its publish time [ns].

        A chunk is finished after the message that takes it past
        ``chunk_size``, as the library's writer does after each message.
        """
        if channel_id not in self._channels:
            raise ValueError(f"unknown channel id {channel_id}")
        pack, opcode, limit = _MESSAGE.pack, Opcode.MESSAGE, self._chunk_size
        batch = zip(messages, publish_times)
        while True:
            parts, entries, offset = self._parts, [], self._size
            for data, publish_time in batch:
                parts.append(pack(opcode, _MESSAGE_FIXED + len(data), channel_id, sequence, log_time, publish_time))
                parts.append(data)
                entries += (log_time, offset)
                offset += _MESSAGE.size + len(data)
                if offset > limit:
                    break
            if not entries:
                return
            self._count(channel_id, log_time, entries, offset)
            if offset <= limit:
                return
            self._finish_chunk()

    def _count(self, channel_id, log_time, entries, size):
        """Book messages just appended to the chunk: its index, size and times, the statistics."""
        n = len(entries) // 2
        self._index.setdefault(channel_id, []).extend(entries)
        self._size = size
        stats = self._stats
        stats.message_start_time = log_time if stats.message_count == 0 else min(log_time, stats.message_start_time)
        stats.message_end_time = max(log_time, stats.message_end_time)
        stats.channel_message_counts[channel_id] += n
        stats.message_count += n
        self._start = log_time if self._messages == 0 else min(self._start, log_time)
        self._end = max(self._end, log_time)
        self._messages += n

    def add_metadata(self, name: str, data: dict) -> None:
        """A Metadata record outside any chunk (the chunk in progress stays open)."""
        record = _records(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(MetadataIndex(offset=self._stream.tell(), length=len(record), name=name))
        self._stats.metadata_count += 1
        self._stream.write(record)

    def flush(self) -> None:
        """Finish the chunk in progress (if it holds a message)."""
        self._finish_chunk()
        if hasattr(self._stream, "flush"):
            self._stream.flush()

    def finish(self) -> None:
        """The last chunk, Data End, the summary, the footer and the closing magic."""
        self._finish_chunk()
        self._stream.write(_records(DataEnd(0)))
        summary_start = self._stream.tell()
        builder = RecordBuilder()
        offsets = []

        def group(opcode, records):
            start = builder.count
            for record in records:
                record.write(builder)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=builder.count - start))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [self._stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        start = 0 if not summary else summary_start
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, start, offset_start), zlib.crc32(summary))
        self._stream.write(summary + _records(Footer(summary_start=start, summary_offset_start=offset_start,
                                                     summary_crc=crc)) + MAGIC)

    # ------------------------------------------------------------ chunks
    def _maybe_finish_chunk(self):
        if self._size > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self):
        if self._messages == 0:
            return
        self._stats.chunk_count += 1
        data = b"".join(self._parts)
        compressed = self._compress(data) if self._compress is not None else data
        chunk = _records(Chunk(compression=self._compression, data=compressed, message_start_time=self._start,
                               message_end_time=self._end, uncompressed_crc=zlib.crc32(data),
                               uncompressed_size=len(data)))
        chunk_start = self._stream.tell()
        index_start = chunk_start + len(chunk)
        offsets, indexes, at = {}, [], index_start
        for channel_id, entries in self._index.items():
            body = struct.pack(f"<HI{len(entries)}Q", channel_id, 8 * len(entries), *entries)
            record = struct.pack("<BQ", Opcode.MESSAGE_INDEX, len(body)) + body
            offsets[channel_id] = at
            at += len(record)
            indexes.append(record)
        self._stream.write(chunk + b"".join(indexes))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._start, message_end_time=self._end, chunk_start_offset=chunk_start,
            chunk_length=len(chunk), message_index_offsets=offsets, message_index_length=at - index_start,
            compression=self._compression, compressed_size=len(compressed), uncompressed_size=len(data)))
        self._reset_chunk()
