"""A lean chunked MCAP writer whose files are byte-identical to mcap's `Writer`.

Why it exists: a depth-less `atcrf convert` spent about half its time in mcap's Writer, whose
`add_message` does much per message in Python (a `Message` dataclass, a record builder over
BytesIO, a message index and statistics updated per message). This writer appends each message as
one `struct.pack` of its fixed header plus the payload to a bytearray and its (log time, offset)
pair to a per-channel list, several times cheaper per message (bench/RESULTS.md,
"bench/convert.py"); the chunk's times, the statistics and the message indexes are derived once
per chunk. What remains of writing a session file is mostly zstd.

Its output is the same bytes as `mcap.writer.Writer(stream, chunk_size, compression,
enable_crcs=True, enable_data_crcs=True)` given the same calls (tests/test_session_mcap_writer.py
checks this on random call sequences and on session files): the same record order (header;
schemas and channels inside the chunk where they were registered; chunks, each followed by its
message indexes; metadata written where it was added, before the open chunk; data end with the
data section CRC; summary with schemas, channels, statistics, chunk indexes, the empty attachment
index group, metadata indexes, summary offsets; footer), the same chunk splitting (a chunk is
closed as soon as its uncompressed records pass chunk_size, after a message or a registration)
and the same compressors. The non-message records are serialized by mcap's own record classes.
It supports only what session files use: chunking, all indexes, statistics, CRCs on. (Verified
against the installed mcap, 1.6.0; the tests tell when an upgrade writes other bytes.)
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Sequence
from typing import IO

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
from mcap.writer import MCAP0_MAGIC, CompressionType

MESSAGE_HEADER = struct.Struct("<BQHIQQ")
"""opcode, record length, channel id, sequence, log time, publish time: a Message record up to its data."""
MESSAGE_FIELDS_SIZE = 2 + 4 + 8 + 8
CHUNK_HEADER = struct.Struct("<BQQQQI")
"""opcode, record length, message start and end time, uncompressed size and CRC: a Chunk record up
to its compression string."""
MESSAGE_INDEX_HEADER = struct.Struct("<BQHI")
"""opcode, record length, channel id, byte length of the (log time, offset) pairs."""


def compressor(compression: CompressionType) -> tuple[Callable[[bytes | bytearray], bytes] | None, str]:
    """The function mcap's Writer compresses chunks with, and the name it records."""
    if compression == CompressionType.ZSTD:
        import zstandard

        return zstandard.compress, "zstd"
    if compression == CompressionType.LZ4:
        import lz4.frame

        return lz4.frame.compress, "lz4"
    return None, ""


def records_bytes(*records: McapRecord) -> bytes:
    """mcap's serialization of `records`, one after the other."""
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return builder.end()


class ChunkedMcapWriter:
    """Writes an MCAP file with mcap `Writer`'s bytes; the same methods for what session files use."""

    def __init__(self, output: IO[bytes], chunk_size: int, compression: CompressionType = CompressionType.ZSTD):
        self._stream = output
        self._chunk_size = chunk_size
        self._compress, self._compression = compressor(compression)
        self._position = 0
        self._data_crc = 0
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk = bytearray()
        self._chunk_entries: dict[int, list[int]] = {}
        """channel id -> log time, offset, log time, offset, ... of the open chunk's messages"""
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._message_counts: dict[int, int] = {}
        self._message_start_time = 0
        self._message_end_time = 0

    def _write_data(self, data: bytes | bytearray) -> None:
        """Write to the data section, which the data section CRC covers."""
        self._stream.write(data)
        self._data_crc = zlib.crc32(data, self._data_crc)
        self._position += len(data)

    def start(self, profile: str = "", library: str = "") -> None:
        self._position = self._stream.tell()
        self._write_data(MCAP0_MAGIC)
        self._write_data(records_bytes(Header(profile, library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        self._chunk += records_bytes(schema)
        self._maybe_finalize_chunk()
        return schema.id

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str] | None = None
    ) -> int:
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            metadata=dict(metadata or {}),
            schema_id=schema_id,
        )
        self._channels.append(channel)
        self._chunk += records_bytes(channel)
        self._maybe_finalize_chunk()
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        chunk = self._chunk
        entries = self._chunk_entries.get(channel_id)
        if entries is None:
            entries = self._chunk_entries[channel_id] = []
        entries += (log_time, len(chunk))
        chunk += MESSAGE_HEADER.pack(
            Opcode.MESSAGE, MESSAGE_FIELDS_SIZE + len(data), channel_id, sequence, log_time, publish_time
        )
        chunk += data
        if len(chunk) > self._chunk_size:
            self._finalize_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record, written at once into the data section (before the open chunk, as
        mcap's Writer does)."""
        record = records_bytes(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._position, length=len(record), name=name))
        self._write_data(record)

    def _maybe_finalize_chunk(self) -> None:
        if len(self._chunk) > self._chunk_size:
            self._finalize_chunk()

    def _finalize_chunk(self) -> None:
        """Write the open chunk and its message indexes, when it holds a message (registrations
        alone stay for the next chunk)."""
        if not self._chunk_entries:
            return
        chunk, entries = self._chunk, self._chunk_entries
        times = [t for channel_entries in entries.values() for t in channel_entries[0::2]]
        start_time, end_time = min(times), max(0, *times)
        if not self._chunk_indexes:
            self._message_start_time = start_time
        self._message_start_time = min(self._message_start_time, start_time)
        self._message_end_time = max(self._message_end_time, end_time)
        for channel_id, channel_entries in entries.items():
            self._message_counts[channel_id] = self._message_counts.get(channel_id, 0) + len(channel_entries) // 2

        compressed = chunk if self._compress is None else self._compress(chunk)
        name = self._compression.encode()
        head = CHUNK_HEADER.pack(
            Opcode.CHUNK,
            8 + 8 + 8 + 4 + 4 + len(name) + 8 + len(compressed),
            start_time,
            end_time,
            len(chunk),
            zlib.crc32(chunk),
        )
        chunk_start = self._position
        self._write_data(head + struct.pack("<I", len(name)) + name + struct.pack("<Q", len(compressed)))
        self._write_data(compressed)
        chunk_length = self._position - chunk_start

        offsets: dict[int, int] = {}
        indexes = []
        index_start = self._position
        index_length = 0
        for channel_id, channel_entries in entries.items():
            offsets[channel_id] = index_start + index_length
            pairs = struct.pack(f"<{len(channel_entries)}Q", *channel_entries)
            record = MESSAGE_INDEX_HEADER.pack(Opcode.MESSAGE_INDEX, 2 + 4 + len(pairs), channel_id, len(pairs)) + pairs
            indexes.append(record)
            index_length += len(record)
        self._write_data(b"".join(indexes))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start_time,
                message_end_time=end_time,
                chunk_start_offset=chunk_start,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=index_length,
                compression=self._compression,
                compressed_size=len(compressed),
                uncompressed_size=len(chunk),
            )
        )
        self._chunk = bytearray()
        self._chunk_entries = {}

    def finish(self) -> None:
        """The last chunk, data end, summary and footer. The stream is left open."""
        self._finalize_chunk()
        self._write_data(records_bytes(DataEnd(self._data_crc)))
        summary_start = self._position
        statistics = Statistics(
            attachment_count=0,
            channel_count=len(self._channels),
            channel_message_counts=self._message_counts,
            chunk_count=len(self._chunk_indexes),
            message_count=sum(self._message_counts.values()),
            message_end_time=self._message_end_time,
            message_start_time=self._message_start_time,
            metadata_count=len(self._metadata_indexes),
            schema_count=len(self._schemas),
        )
        groups: list[tuple[Opcode, Sequence[McapRecord]]] = [
            (Opcode.SCHEMA, self._schemas),
            (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [statistics]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, []),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
        summary = bytearray()
        group_offsets = []
        for opcode, records in groups:
            group = records_bytes(*records)
            group_offsets.append(
                SummaryOffset(group_opcode=opcode, group_start=summary_start + len(summary), group_length=len(group))
            )
            summary += group
        summary_offset_start = summary_start + len(summary)
        summary += records_bytes(*group_offsets)
        footer_fields = struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start)
        summary_crc = zlib.crc32(footer_fields, zlib.crc32(summary))
        self._stream.write(summary)
        self._stream.write(
            records_bytes(
                Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=summary_crc)
            )
        )
        self._stream.write(MCAP0_MAGIC)
