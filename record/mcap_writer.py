"""An MCAP writer whose message path is one struct.pack into the open chunk: the bytes of
`mcap.writer.Writer(stream, chunk_size, CompressionType.ZSTD)` with its defaults (every index,
schemas and channels repeated in the summary, statistics, summary offsets, CRCs, no data-section
CRC), made by the same calls in the same order (tests/test_mcap_writer.py compares the two, and
tests/test_golden.py the goldens byte for byte). The records other than messages and message
indexes are the mcap package's own (`mcap.records`).

Why: mcap's Writer.add_message builds a Message dataclass and writes it field by field: 11 us a
message here against 1 us, twice for each sensor/ranges message (ours and its Foxglove rays),
about 30 % of the recorder's time per message before (record/README.md, "Throughput")."""

from __future__ import annotations

import struct
import zlib
from typing import BinaryIO

import zstandard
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
from mcap.writer import MCAP0_MAGIC

_MESSAGE = struct.Struct("<BQHIQQ")       # opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
_MESSAGE_INDEX = struct.Struct("<BQHI")   # opcode, record length, channel id, length of the (time, offset) pairs
_FOOTER_HEAD = struct.Struct("<BQQQ")


def _record(write) -> bytes:
    builder = RecordBuilder()
    write(builder)
    return builder.end()


class ChunkedWriter:
    def __init__(self, stream: BinaryIO, chunk_size: int):
        self._stream = stream
        self._chunk_size = chunk_size
        self._chunk = bytearray()                  # the open chunk's records, uncompressed
        self._index: dict[int, list[int]] = {}     # channel id -> log time, offset, log time, ... in the open chunk
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._channel_counts: dict[int, int] = {}  # in the order of each channel's first message, as mcap's
        self._messages = 0
        self._start = self._end = 0

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MCAP0_MAGIC)
        self._stream.write(_record(Header(profile, library).write))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        schema = self._schemas[schema_id] = Schema(id=schema_id, data=data, encoding=encoding, name=name)
        self._chunk += _record(schema.write)
        self._maybe_finish_chunk()
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict | None = None) -> int:
        channel_id = len(self._channels) + 1
        channel = self._channels[channel_id] = Channel(id=channel_id, topic=topic, message_encoding=message_encoding,
                                                       schema_id=schema_id, metadata=dict(metadata or {}))
        self._chunk += _record(channel.write)
        self._maybe_finish_chunk()
        return channel_id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset = self._stream.tell()
        record = _record(Metadata(name=name, metadata=data).write)
        self._stream.write(record)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=len(record), name=name))

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int) -> None:
        # the counts and times of the statistics and chunk index are taken from the message indexes
        # when the chunk is finished: the same figures, a few C loops a chunk instead of Python per message
        chunk = self._chunk
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index += (log_time, len(chunk))
        chunk += _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIELDS + len(data), channel_id, sequence, log_time, publish_time)
        chunk += data
        if len(chunk) > self._chunk_size:
            self._finish_chunk()

    def _maybe_finish_chunk(self) -> None:
        if len(self._chunk) > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        if not self._index:
            return  # schemas and channels alone stay for the next chunk, as mcap's Writer keeps them
        start = min(min(pairs[0::2]) for pairs in self._index.values())
        end = max(max(pairs[0::2]) for pairs in self._index.values())
        for channel_id, pairs in self._index.items():  # in the order of the channels' first messages
            self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + len(pairs) // 2
            self._messages += len(pairs) // 2
        self._start = start if not self._chunk_indexes else min(self._start, start)
        self._end = max(self._end, end)
        data = bytes(self._chunk)
        compressed = zstandard.compress(data)
        chunk = Chunk(compression="zstd", data=compressed, message_start_time=start,
                      message_end_time=end, uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))
        chunk_start = self._stream.tell()
        record = _record(chunk.write)
        self._stream.write(record)
        index_start = chunk_start + len(record)
        offsets, pieces, length = {}, [], 0
        for channel_id, pairs in self._index.items():
            offsets[channel_id] = index_start + length
            pieces.append(_MESSAGE_INDEX.pack(Opcode.MESSAGE_INDEX, 6 + 8 * len(pairs), channel_id, 8 * len(pairs)))
            pieces.append(struct.pack(f"<{len(pairs)}Q", *pairs))
            length += 15 + 8 * len(pairs)
        self._stream.write(b"".join(pieces))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start,
            chunk_length=len(record), message_index_offsets=offsets, message_index_length=length,
            compression="zstd", compressed_size=len(compressed), uncompressed_size=len(data)))
        self._chunk = bytearray()
        self._index = {}

    def flush(self) -> None:
        """Close the open chunk (if it has messages) and flush the stream; no fsync."""
        self._finish_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """The last chunk, the summary and the footer; the stream stays open."""
        self._finish_chunk()
        self._stream.write(_record(DataEnd(0).write))
        summary_start = self._stream.tell()
        summary = RecordBuilder()
        offsets = []

        def group(opcode: Opcode, records) -> None:
            start = summary.count
            for r in records:
                r.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=summary.count - start))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [Statistics(
            attachment_count=0, channel_count=len(self._channels), channel_message_counts=self._channel_counts,
            chunk_count=len(self._chunk_indexes), message_count=self._messages,
            metadata_count=len(self._metadata_indexes), message_start_time=self._start, message_end_time=self._end,
            schema_count=len(self._schemas))])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offset_start = summary_start + summary.count
        for o in offsets:
            o.write(summary)
        data = summary.end()
        crc = zlib.crc32(_FOOTER_HEAD.pack(Opcode.FOOTER, 8 + 8 + 4, summary_start if data else 0, offset_start),
                         zlib.crc32(data))
        self._stream.write(data)
        self._stream.write(_record(Footer(summary_start=summary_start if data else 0, summary_offset_start=offset_start,
                                          summary_crc=crc).write))
        self._stream.write(MCAP0_MAGIC)
