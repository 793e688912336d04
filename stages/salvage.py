"""Damaged recordings read as far as they are valid, one reader per storage kind.

- MCAP (a robot .mcap, a ROS 2 bag's storage file, a session MCAP): a linear scan of every
  record from the start, as mcap's stream reader reads a file without seeking, with chunk CRCs
  checked; the scan stops at the first record that is cut, fails its CRC or does not parse, and
  what came before it is kept. The summary, when it survived, says what was lost.
- ROS 1 bag: re-indexed from its chunks as `rosbag reindex` does: every chunk is decompressed as
  far as its bytes go, and every complete connection and message record in it is kept.
- ROS 2 sqlite3 storage: its rows are read in rowid order until sqlite finds the pages missing.

Each `salvage_*` returns None for an intact file (or one with nothing to recover: not a
recording of its kind at all); for a damaged one it writes a repaired copy (only what was kept)
under `work` and returns its path and the Recovery.
"""

from __future__ import annotations

import bz2
import io
import sqlite3
import struct
from collections.abc import Iterator
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, cast

from stages.errors import InputError
from stages.recovery import Recovery, estimate

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROS1_MAGIC = b"#ROSBAG V2.0\n"
MAX_CHUNK_BYTES = 1 << 30  # the most a chunk may claim uncompressed (recorders write a few MB)


class OversizedRecord(InputError):
    """A record or chunk claiming more bytes than the file holds, or a chunk claiming more than
    MAX_CHUNK_BYTES uncompressed: refused from its header, before anything is allocated for it."""

    def __init__(self, path: Path | str, offset: int, what: str, claimed: int, limit: int, bound: str):
        super().__init__(path, f"byte {offset}", f"{what} claims {claimed} bytes", f"at most {limit}, {bound}")


def check_claim(path: Path, offset: int, what: str, claimed: int, limit: int = MAX_CHUNK_BYTES) -> None:
    """OversizedRecord unless `claimed` is at most `limit` (by default MAX_CHUNK_BYTES)."""
    if claimed > limit:
        bound = "the chunk size atcrf reads" if limit == MAX_CHUNK_BYTES else "the bytes the file holds"
        raise OversizedRecord(path, offset, what, claimed, limit, bound)


def frame_claim(compression: str, head: bytes) -> int | None:
    """The content size a zstd or lz4 frame header declares (its decompressor allocates that
    much at once), None when it declares none or does not parse."""
    if compression == "zstd":
        import zstandard

        try:
            size = zstandard.get_frame_parameters(head).content_size
        except zstandard.ZstdError:
            return None
        return None if size in (0, zstandard.CONTENTSIZE_UNKNOWN, zstandard.CONTENTSIZE_ERROR) else size
    if compression == "lz4":
        from lz4.frame import get_frame_info

        try:
            return get_frame_info(head).get("content_size") or None
        except RuntimeError:
            return None
    return None


class BoundedFile:
    """A binary file whose read(n) never asks for more than the bytes left in it, so that a
    length field read from the file allocates at most the file's size (no io base class: mcap
    would put a RawIOBase behind a BufferedReader, which allocates what it is asked for)."""

    def __init__(self, stream, size: int):
        self._stream = stream
        self._size = size

    def read(self, n: int = -1) -> bytes:
        left = max(self._size - self._stream.tell(), 0)
        return self._stream.read(left if n is None or n < 0 else min(n, left))

    def seek(self, offset: int, whence: int = 0) -> int:
        return self._stream.seek(offset, whence)

    def tell(self) -> int:
        return self._stream.tell()

    def seekable(self) -> bool:
        return True


def check_mcap_bounds(path: Path) -> None:
    """Refuse (OversizedRecord) an MCAP whose chunks, chunk indexes or their compressed frames
    claim more than MAX_CHUNK_BYTES uncompressed or bytes outside the file, from the record
    headers alone (every top-level record is stepped over, none is read whole). A record the
    file ends inside ends the check: the file is cut, and stages.salvage reads what came before."""
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as stream:
        pos = len(MCAP_MAGIC)
        while pos + 9 <= size:
            stream.seek(pos)
            opcode, length = struct.unpack("<BQ", stream.read(9))
            if length > size - pos - 9 or opcode == 0x02:  # cut, or the footer
                return
            body = stream.read(min(length, 4096))
            if opcode == 0x06:
                _check_chunk(path, pos, length, body)
            elif opcode == 0x08:
                _check_chunk_index(path, pos, size, body)
            pos += 9 + length


def _check_chunk(path: Path, pos: int, length: int, body: bytes) -> None:
    if len(body) < 32:
        return
    (claimed,) = struct.unpack_from("<Q", body, 16)
    check_claim(path, pos, "the chunk", claimed)
    (name_len,) = struct.unpack_from("<I", body, 28)
    head = body[32 + name_len + 8 : 32 + name_len + 8 + 32]
    declared = frame_claim(body[32 : 32 + name_len].decode("ascii", "replace"), head)
    if declared is not None:
        check_claim(path, pos, "the chunk's compressed frame", declared, min(claimed, MAX_CHUNK_BYTES))


def _check_chunk_index(path: Path, pos: int, size: int, body: bytes) -> None:
    if len(body) < 36:
        return
    _, _, start, length, map_len = struct.unpack_from("<QQQQI", body, 0)
    check_claim(path, pos, f"the chunk index of the chunk at byte {start}", start + length, size)
    at = 36 + map_len + 8
    if at + 4 > len(body):
        return
    (name_len,) = struct.unpack_from("<I", body, at)
    if at + 4 + name_len + 16 <= len(body):
        compressed, claimed = struct.unpack_from("<QQ", body, at + 4 + name_len)
        check_claim(path, pos, f"the chunk index of the chunk at byte {start}", compressed, length)
        check_claim(path, pos, f"the chunk index of the chunk at byte {start}", claimed)


# ---------------------------------------------------------------------------------------------
# MCAP


@dataclass
class McapScan:
    """What a linear scan of an MCAP file found: the records before any damage."""

    size: int
    good_end: int = 0  # the byte just after the last record kept
    damage: str | None = None  # None: intact through the footer and magic
    messages: int = 0
    start_ns: int | None = None
    end_ns: int | None = None

    def saw(self, log_time: int) -> None:
        self.messages += 1
        self.start_ns = log_time if self.start_ns is None else min(self.start_ns, log_time)
        self.end_ns = log_time if self.end_ns is None else max(self.end_ns, log_time)


def mcap_records(path: Path, scan: McapScan) -> Iterator[Any]:
    """Every record of an MCAP file up to its damage (chunks broken up into their records),
    filling `scan`; stops quietly at the damage, which `scan.damage` names."""
    from mcap.records import Chunk, Footer, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    check_mcap_bounds(path)
    with open(path, "rb") as raw:
        stream = BoundedFile(raw, scan.size)
        reader = StreamReader(
            cast(IO[bytes], stream), emit_chunks=True, validate_crcs=True, record_size_limit=scan.size
        )
        records = reader.records
        footer = False
        while True:
            try:
                record = next(records)
                inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else [record]
            except StopIteration:
                break
            except Exception as exc:  # mcap, zstd and lz4 raise many types for a cut or flipped record
                scan.damage = _mcap_damage(exc, scan)
                yield from _cut_chunk_records(stream, scan)
                return
            for item in inner:
                if isinstance(item, Message):
                    scan.saw(item.log_time)
                yield item
            scan.good_end = stream.tell()
            footer = footer or isinstance(record, Footer)
        if not footer:
            scan.damage = f"no footer after byte {scan.good_end}"


def _cut_chunk_records(stream, scan: McapScan) -> Iterator[Any]:
    """The complete records at the start of a chunk the file ends inside (a recorder killed
    mid-chunk): its content decompressed as far as its bytes go, cut at the last whole record."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Message, Schema

    stream.seek(scan.good_end)
    data = stream.read()
    head = 1 + 8 + 8 + 8 + 8 + 4 + 4
    if len(data) < head or data[0] != 0x06:
        return
    (length,) = struct.unpack_from("<Q", data, 1)
    if 9 + length <= len(data):  # complete but unreadable (a CRC or a record inside failed): dropped whole
        return
    (claimed,) = struct.unpack_from("<Q", data, 1 + 8 + 16)
    (name_len,) = struct.unpack_from("<I", data, head - 4)
    compression = data[head : head + name_len].decode("ascii", "replace")
    limit = min(claimed, MAX_CHUNK_BYTES)
    content = _decompress_prefix(compression.encode() or b"none", data[head + name_len + 8 :], limit)
    readers = {0x03: Schema.read, 0x04: Channel.read}
    start, pos = scan.good_end + head + name_len + 8, 0
    while pos + 9 <= len(content):
        opcode = content[pos]
        (size,) = struct.unpack_from("<Q", content, pos + 1)
        if pos + 9 + size > len(content):
            return
        body = ReadDataStream(io.BytesIO(content[pos + 9 : pos + 9 + size]))
        try:
            record = (
                Message.read(body, size) if opcode == 0x05 else readers[opcode](body) if opcode in readers else None
            )
        except Exception:  # a record that does not parse ends what is kept
            return
        pos += 9 + size
        if not compression:  # the bytes kept are known only when the content is stored as is
            scan.good_end = start + pos
        if record is None:
            continue
        if isinstance(record, Message):
            scan.saw(record.log_time)
        yield record


def _mcap_damage(exc: Exception, scan: McapScan) -> str:
    if type(exc).__name__ in ("RecordLengthLimitExceeded", "EndOfFile"):
        return f"the file ends inside the record at byte {scan.good_end} of {scan.size}"
    return f"unreadable record at byte {scan.good_end} of {scan.size} ({type(exc).__name__}: {exc})"


def scan_mcap(path: Path) -> McapScan:
    """Scan an MCAP file linearly without keeping its records."""
    scan = McapScan(size=Path(path).stat().st_size)
    for _ in mcap_records(path, scan):
        pass
    return scan


def mcap_recovery(path: Path, scan: McapScan, claimed: tuple[int, int] | None = None) -> Recovery:
    """What a damaged MCAP lost: exact from its summary when that survived, or from `claimed`
    (messages, end stamp ns) when known otherwise, else estimated."""
    from mcap.reader import make_reader

    assert scan.damage is not None
    dropped_bytes = scan.size - scan.good_end
    try:
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
        stats = summary.statistics if summary is not None else None
    except Exception:  # a cut file has no footer to find the summary from: estimated below
        stats = None
    if stats is not None and stats.message_count >= scan.messages:
        lost_ns = stats.message_end_time - (scan.end_ns if scan.end_ns is not None else stats.message_start_time)
        return Recovery(
            str(path), scan.damage, scan.messages, stats.message_count - scan.messages, dropped_bytes, lost_ns / 1e9
        )
    if claimed is not None and claimed[0] >= scan.messages:
        lost = (claimed[1] - scan.end_ns) / 1e9 if scan.end_ns is not None else None
        return Recovery(str(path), scan.damage, scan.messages, claimed[0] - scan.messages, dropped_bytes, lost)
    span = (scan.end_ns - scan.start_ns) if scan.start_ns is not None and scan.end_ns is not None else 0
    return estimate(path, scan.damage, scan.messages, span, scan.good_end, dropped_bytes)


def salvage_mcap(path: Path, work: Path, claimed: tuple[int, int] | None = None) -> tuple[Path, Recovery] | None:
    """None for an intact MCAP; else a copy of its records before the damage, and the Recovery
    (`claimed`: what a ROS 2 folder's metadata says the whole recording held)."""
    from mcap.records import Channel, Header, Message, Metadata, Schema
    from mcap.writer import CompressionType, Writer

    scan = scan_mcap(path)
    if scan.damage is None:
        return None
    out = Path(work) / Path(path).name
    again = McapScan(size=scan.size)
    with open(out, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        started = False
        for record in mcap_records(path, again):
            if isinstance(record, Header):
                writer.start(profile=record.profile, library=record.library)
                started = True
            elif not started:
                continue
            elif isinstance(record, Schema) and record.id not in schema_ids:
                schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel) and record.id not in channel_ids:
                channel_ids[record.id] = writer.register_channel(
                    record.topic, record.message_encoding, schema_ids.get(record.schema_id, 0), dict(record.metadata)
                )
            elif isinstance(record, Message) and record.channel_id in channel_ids:
                writer.add_message(
                    channel_ids[record.channel_id], record.log_time, record.data, record.publish_time, record.sequence
                )
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
        if not started:  # not an MCAP file at all: nothing to recover, the plain reader says why
            return None
        writer.finish()
    return out, mcap_recovery(path, scan, claimed)


# ---------------------------------------------------------------------------------------------
# ROS 1 bag

_OP_MSG, _OP_HEADER, _OP_CHUNK, _OP_CHUNK_INFO, _OP_CONNECTION = 0x02, 0x03, 0x05, 0x06, 0x07


def _uint(fields: dict[str, bytes], name: str, width: int = 4) -> int:
    """A little-endian unsigned header field, 0 when it is missing or not `width` bytes."""
    value = fields.get(name, b"")
    return int.from_bytes(value, "little") if len(value) == width else 0


def _fields(data: bytes | memoryview) -> dict[str, bytes]:
    """A ROS 1 record header (or connection data): length-prefixed name=value fields."""
    fields: dict[str, bytes] = {}
    pos = 0
    while pos + 4 <= len(data):
        (n,) = struct.unpack_from("<I", data, pos)
        item = bytes(data[pos + 4 : pos + 4 + n])
        if len(item) < n or b"=" not in item:
            raise ValueError("bad header field")
        name, _, value = item.partition(b"=")
        fields[name.decode("ascii", "replace")] = value
        pos += 4 + n
    return fields


def _ros1_records(data: bytes | memoryview, pos: int) -> Iterator[tuple[dict[str, bytes], memoryview, int]]:
    """(header fields, data, end offset) of every complete record from pos on; stops at the
    first record cut short or not parseable."""
    view = memoryview(data)
    while pos + 4 <= len(view):
        (hlen,) = struct.unpack_from("<I", view, pos)
        if pos + 8 + hlen > len(view):
            return
        try:
            header = _fields(view[pos + 4 : pos + 4 + hlen])
        except ValueError:
            return
        (dlen,) = struct.unpack_from("<I", view, pos + 4 + hlen)
        start = pos + 8 + hlen
        if len(header.get("op", b"")) != 1 or start + dlen > len(view):
            return
        yield header, view[start : start + dlen], start + dlen
        pos = start + dlen


def _decompress_prefix(compression: bytes, data: bytes, limit: int) -> bytes:
    """As much of a chunk's content as its (possibly cut) bytes give, at most `limit` bytes
    (what the chunk claims: a chunk that inflates past its claim stops there)."""
    if compression == b"none":
        return data[:limit]
    if compression == b"bz2":
        try:
            return bz2.BZ2Decompressor().decompress(data, max_length=limit)
        except (OSError, EOFError):
            return b""
    if compression == b"zstd":
        import zstandard

        pieces: list[bytes] = []
        reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data))
        try:
            while (got := sum(map(len, pieces))) < limit and (piece := reader.read(min(limit - got, 1 << 20))):
                pieces.append(piece)
        except zstandard.ZstdError:
            pass
        return b"".join(pieces)
    if compression == b"lz4":
        from lz4.frame import LZ4FrameDecompressor

        try:
            return LZ4FrameDecompressor().decompress(data, max_length=limit)
        except RuntimeError:
            return b""
    return b""


@dataclass
class _Ros1Salvage:
    connections: dict[int, dict[str, str]] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)  # (conn, time ns, data)
    good_end: int = 0
    cut_chunk: bool = False


def _ros1_time(value: bytes) -> int:
    sec, nsec = struct.unpack("<II", value)
    return sec * 1_000_000_000 + nsec


def _ros1_intact(path: Path, data: bytes) -> bool:
    """True when the bag header's index position points at a complete index section whose chunk
    infos point at chunks, each compressed one inflating to exactly what it claims (rosbags
    inflates a chunk whole). OversizedRecord for a chunk claiming more than MAX_CHUNK_BYTES."""
    first = next(_ros1_records(data, len(ROS1_MAGIC)), None)
    if first is None or first[0].get("op") != bytes([_OP_HEADER]):
        return False
    index_pos = _uint(first[0], "index_pos", 8)
    if index_pos == 0 or index_pos >= len(data):
        return False
    chunks: dict[int, tuple[dict[str, bytes], memoryview]] = {}
    start = len(ROS1_MAGIC)
    for header, body, end in _ros1_records(data, start):
        if header["op"] == bytes([_OP_CHUNK]):
            check_claim(path, start, "the chunk", _uint(header, "size"))
            chunks[start] = header, body
        start = end
    tail = list(_ros1_records(data, index_pos))
    if len(tail) != _uint(first[0], "conn_count") + _uint(first[0], "chunk_count"):
        return False
    if tail and tail[-1][2] != len(data):
        return False
    if any(h["op"] == bytes([_OP_CHUNK_INFO]) and _uint(h, "chunk_pos", 8) not in chunks for h, _, _ in tail):
        return False
    for header, body in chunks.values():
        compression, claimed = header.get("compression", b"none"), _uint(header, "size")
        if compression != b"none" and len(_decompress_prefix(compression, bytes(body), claimed + 1)) != claimed:
            return False
    return True


def _take_chunk(found: _Ros1Salvage, header: dict[str, bytes], body: bytes | memoryview) -> tuple[int, int]:
    """Keep the complete records of a chunk (cut or not); (their end in the content, the
    content's size the chunk header claims)."""
    claimed = _uint(header, "size")
    content = _decompress_prefix(header.get("compression", b"none"), bytes(body), min(claimed, MAX_CHUNK_BYTES))
    end = 0
    for inner, inner_body, record_end in _ros1_records(content, 0):
        _take_ros1(found, inner, inner_body)
        end = record_end
    return end, claimed


def _reindex_ros1(data: bytes) -> _Ros1Salvage:
    """Every complete connection and message record of the bag's chunks, as `rosbag reindex`
    finds them, up to the first chunk that is cut or does not parse."""
    found = _Ros1Salvage()
    for header, body, end in _ros1_records(data, len(ROS1_MAGIC)):
        if header["op"][0] == _OP_CHUNK:
            inner_end, size = _take_chunk(found, header, body)
            if inner_end < size:  # complete on disk but its content ends early: damaged
                found.cut_chunk = True
                return found
        else:
            _take_ros1(found, header, body)
        found.good_end = end
    # the record the parser stopped at: a chunk the file ends inside keeps its complete records
    rest = memoryview(data)[found.good_end :]
    if len(rest) > 8:
        (hlen,) = struct.unpack_from("<I", rest, 0)
        try:
            header = _fields(rest[4 : 4 + hlen]) if 8 + hlen <= len(rest) else {}
        except ValueError:
            header = {}
        if header.get("op") == bytes([_OP_CHUNK]):
            inner_end, _ = _take_chunk(found, header, rest[8 + hlen :])
            found.cut_chunk = True
            # the bytes kept are known only when the content is stored as is
            stored = header.get("compression", b"none") == b"none"
            found.good_end += 8 + hlen + inner_end if stored else len(rest)
    return found


def _take_ros1(found: _Ros1Salvage, header: dict[str, bytes], body: memoryview) -> None:
    op = header["op"][0]
    if op == _OP_CONNECTION and len(header.get("conn", b"")) == 4:
        conn = _uint(header, "conn")
        try:
            info = _connection_info(_fields(body) | {"topic": header.get("topic", b"")})
        except ValueError:
            return
        if info is not None:
            found.connections.setdefault(conn, info)
    elif op == _OP_MSG and len(header.get("conn", b"")) == 4 and len(header.get("time", b"")) == 8:
        conn = _uint(header, "conn")
        if conn in found.connections:
            found.messages.append((conn, _ros1_time(header["time"]), bytes(body)))


def _connection_info(fields: dict[str, bytes]) -> dict[str, str] | None:
    """A connection record's fields as text, None when a damaged one could not be written again
    (not UTF-8, no md5sum, a type without its package, a latching flag that is not a number)."""
    try:
        info = {name: value.decode() for name, value in fields.items()}
    except UnicodeDecodeError:
        return None
    if not info.get("md5sum") or "/" not in info.get("type", "") or not (info.get("latching") or "0").isdigit():
        return None
    return info


def salvage_ros1(path: Path, work: Path) -> tuple[Path, Recovery] | None:
    """None for a ROS 1 bag with a complete index; else a re-indexed copy and the Recovery."""
    from rosbags.rosbag1 import Writer

    data = Path(path).read_bytes()
    if not data.startswith(ROS1_MAGIC) or _ros1_intact(path, data):
        return None
    found = _reindex_ros1(data)
    if not found.connections:  # no record readable: nothing to recover, the plain reader says why
        return None
    out = Path(work) / Path(path).name
    writer = Writer(out)
    writer.open()
    try:
        conns = {}
        added: dict[tuple, Any] = {}  # a connection twice under two ids (a damaged id) is written once
        for conn, f in sorted(found.connections.items()):
            pkg, _, name = f["type"].partition("/")
            key = (f["topic"], f["type"], f["md5sum"], f.get("callerid"), f.get("latching"))
            if key not in added:
                added[key] = writer.add_connection(
                    f["topic"],
                    f"{pkg}/msg/{name}",
                    msgdef=f.get("message_definition", ""),
                    md5sum=f["md5sum"],
                    callerid=f.get("callerid"),
                    latching=int(f["latching"] or 0) if "latching" in f else None,
                )
            conns[conn] = added[key]
        for conn, stamp, raw in found.messages:
            writer.write(conns[conn], stamp, raw)
    finally:
        writer.close()
    damage = "cut mid-chunk" if found.cut_chunk else "no index"
    damage += f" after byte {found.good_end} of {len(data)}"
    times = [t for _, t, _ in found.messages]
    span = max(times) - min(times) if times else 0
    return out, estimate(path, damage, len(found.messages), span, found.good_end, len(data) - found.good_end)


# ---------------------------------------------------------------------------------------------
# ROS 2 sqlite3


def _sqlite_intact(path: Path) -> bool:
    try:
        with closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True)) as db:
            return db.execute("PRAGMA quick_check").fetchone() == ("ok",)
    except sqlite3.DatabaseError:
        return False


def _sqlite_missing_bytes(path: Path) -> int:
    """Bytes the database header says the file holds beyond its present size."""
    head = Path(path).read_bytes()[:32]
    if len(head) < 32:
        return 0
    page_size = struct.unpack(">H", head[16:18])[0]
    page_size = 65536 if page_size == 1 else page_size
    pages = struct.unpack(">I", head[28:32])[0]
    return max(page_size * pages - Path(path).stat().st_size, 0)


def _whole_pages(path: Path, copy: Path) -> Path:
    """A copy of a database cut to its whole pages, its header's page count set to them, so
    that sqlite reads the pages present instead of calling the whole file malformed."""
    data = bytearray(Path(path).read_bytes())
    if len(data) >= 100:
        page_size = struct.unpack(">H", data[16:18])[0]
        page_size = 65536 if page_size == 1 else max(page_size, 512)  # sqlite's smallest page
        pages = len(data) // page_size
        del data[pages * page_size :]
        data[28:32] = struct.pack(">I", pages)
    copy.write_bytes(bytes(data))
    return copy


def _intact_rows(src: sqlite3.Connection, name: str) -> tuple[list[tuple], str | None]:
    """A table's rows in rowid order up to its first missing page, and what stopped them."""
    query = f'SELECT rowid, * FROM "{name}" WHERE rowid > ? ORDER BY rowid'
    kept: list[tuple] = []
    try:
        kept.extend(src.execute(query, (-(2**63),)))
        return [row[1:] for row in kept], None
    except sqlite3.DatabaseError as exc:
        problem = f"pages missing in table {name} ({exc})"
    # the cursor steps one row ahead of the row it returns: the rows after the last one kept,
    # one query each, until the damage
    while True:
        try:
            row = src.execute(query + " LIMIT 1", (kept[-1][0] if kept else -(2**63),)).fetchone()
        except sqlite3.DatabaseError:
            break
        if row is None or (kept and row[0] <= kept[-1][0]):  # a damaged b-tree stepping back ends it
            break
        kept.append(row)
    return [row[1:] for row in kept], problem


def salvage_sqlite(path: Path, work: Path, claimed: tuple[int, int] | None = None) -> tuple[Path, Recovery] | None:
    """None for an intact .db3; else a copy of every table's rows readable in rowid order, and
    the Recovery. `claimed` is (messages, end stamp ns) from the bag's metadata.yaml, if known."""
    if _sqlite_intact(path):
        return None
    out = Path(work) / Path(path).name
    pages = _whole_pages(path, Path(work) / f"pages-{Path(path).name}")
    damage = "damaged pages"
    read = 0
    stamps: list[int] = []
    with closing(sqlite3.connect(f"file:{pages}?mode=ro", uri=True)) as src, closing(sqlite3.connect(out)) as dst:
        try:
            tables = src.execute("SELECT name, sql FROM sqlite_master WHERE type = 'table'").fetchall()
            indexes = src.execute("SELECT sql FROM sqlite_master WHERE type = 'index' AND sql IS NOT NULL").fetchall()
        except sqlite3.DatabaseError as exc:
            tables, indexes, damage = [], [], f"unreadable schema ({exc})"
        try:
            for name, sql in tables:
                dst.execute(sql)
                kept, problem = _intact_rows(src, name)
                damage = problem or damage
                if kept:
                    dst.executemany(f'INSERT INTO "{name}" VALUES ({", ".join("?" * len(kept[0]))})', kept)
                columns = [row[1] for row in src.execute(f'PRAGMA table_info("{name}")')]
                if name == "messages":
                    read = len(kept)
                    if "timestamp" in columns:
                        stamps = [row[columns.index("timestamp")] for row in kept]
            for (sql,) in indexes:
                dst.execute(sql)
        except sqlite3.DatabaseError as exc:  # a damaged schema, or rows its constraints refuse
            raise InputError(
                path, None, f"damaged beyond its intact rows: {exc}", "a ROS 2 sqlite3 bag whose rows fit its schema"
            ) from None
        dst.commit()
    if not tables:  # no schema readable: nothing to recover, the plain reader says why
        return None
    dropped_bytes = _sqlite_missing_bytes(path)
    if claimed is not None and claimed[0] >= read:
        lost = (claimed[1] - max(stamps)) / 1e9 if stamps else None
        return out, Recovery(str(path), damage, read, claimed[0] - read, dropped_bytes, lost)
    span = max(stamps) - min(stamps) if stamps else 0
    return out, estimate(path, damage, read, span, Path(path).stat().st_size, dropped_bytes)


# ---------------------------------------------------------------------------------------------
# Any log


def _ros2_claimed(folder: Path) -> tuple[int, int] | None:
    """(messages, last stamp ns) a ROS 2 bag folder's metadata.yaml claims, None when unreadable."""
    from ruamel.yaml import YAML

    try:
        info = YAML(typ="safe").load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        start = int(info["starting_time"]["nanoseconds_since_epoch"])
        return int(info["message_count"]), start + int(info["duration"]["nanoseconds"])
    except Exception:  # a metadata.yaml that does not parse claims nothing
        return None


def salvage_log(path: Path, work: Path) -> tuple[Path, Recovery] | None:
    """None for an intact log (a .bag, .mcap or .db3 file, or a ROS 2 folder of one storage
    file); else the path of a repaired copy under `work` (an empty scratch folder) to read
    instead, and the Recovery."""
    path = Path(path)
    if path.is_dir():
        storage = sorted(p for p in path.iterdir() if p.suffix in (".mcap", ".db3"))
        if len(storage) != 1:
            return None
        claimed = _ros2_claimed(path)  # the folder's metadata.yaml knows what the whole recording held
        if storage[0].suffix == ".db3":
            return salvage_sqlite(storage[0], work, claimed)
        return salvage_mcap(storage[0], work, claimed)
    if path.suffix == ".bag":
        return salvage_ros1(path, work)
    if path.suffix == ".mcap":
        return salvage_mcap(path, work)
    if path.suffix == ".db3":
        return salvage_sqlite(path, work)
    return None
