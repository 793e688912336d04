"""ChunkedMcapWriter writes mcap Writer's bytes: on random call sequences, and on session files
(convert's, annotate's, several chunks, each compression), which mcap, rosbags and inspect read."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from export_data import detected, synthetic_session
from mcap.writer import CompressionType, Writer
from test_session_mcap import make_session

from pipeline.cli import main
from schemas import messages as m
from stages.export.annotate import write_annotated_mcap
from stages.mcap_chunk_writer import ChunkedMcapWriter
from stages.session import Session
from stages.session_mcap import (
    McapSink,
    read_session_mcap,
    session_metadata,
    write_session_frames,
    write_session_header,
    write_session_mcap,
)

COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def mcap_writer(stream, chunk_size: int, compression: CompressionType) -> Writer:
    return Writer(stream, chunk_size=chunk_size, compression=compression, enable_crcs=True, enable_data_crcs=True)


def random_calls(seed: int) -> list[tuple[str, tuple]]:
    """Registrations, messages (unordered times, empty to 3 kB payloads) and metadata in a random order."""
    rng = np.random.default_rng(seed)
    calls: list[tuple[str, tuple]] = []
    schemas = channels = 0
    for _ in range(int(rng.integers(0, 120))):
        r = rng.random()
        if r < 0.05 or (channels == 0 and r < 0.3):
            schemas += 1
            calls.append(("register_schema", (f"pkg/msg/T{schemas}", "ros2msg", rng.bytes(int(rng.integers(0, 200))))))
        elif r < 0.1 and schemas:
            channels += 1
            calls.append(("register_channel", (f"/topic{channels}", "cdr", int(rng.integers(0, schemas + 1)))))
        elif r < 0.12:
            calls.append(
                ("add_metadata", (f"m{rng.integers(3)}", {f"key{i}": "v" * i for i in range(int(rng.integers(3)))}))
            )
        elif channels:
            stamp, data = (
                int(rng.integers(0, 10**12)),
                rng.integers(0, 4, size=int(rng.integers(0, 3000)), dtype=np.uint8).tobytes(),
            )
            calls.append(
                (
                    "add_message",
                    (int(rng.integers(1, channels + 1)), stamp, data, stamp + 5, int(rng.integers(0, 2**32))),
                )
            )
    return calls


def written(writer, calls: list[tuple[str, tuple]], stream: io.BytesIO) -> bytes:
    writer.start(profile="ros2", library="test 1")
    for name, args in calls:
        getattr(writer, name)(*args)
    writer.finish()
    return stream.getvalue()


@pytest.mark.parametrize("compression", COMPRESSIONS)
@pytest.mark.parametrize("chunk_size", [0, 2000, 1 << 20])
def test_random_calls_give_mcap_writers_bytes(compression: str, chunk_size: int) -> None:
    kind = COMPRESSIONS[compression]
    for seed in range(12):
        calls = random_calls(seed)
        ours, theirs = io.BytesIO(), io.BytesIO()
        expected = written(mcap_writer(theirs, chunk_size, kind), calls, theirs)
        assert written(ChunkedMcapWriter(ours, chunk_size, kind), calls, ours) == expected, seed


def test_chunk_splits_where_mcap_writer_splits() -> None:
    """Every chunk size up to 400 bytes, so that some fall exactly where a record ends."""
    calls = [("register_schema", ("a/msg/B", "ros2msg", b"int32 x")), ("register_channel", ("/b", "cdr", 1))]
    calls += [("add_message", (1, 10 - i, bytes(9), i, i)) for i in range(6)]
    calls += [
        ("register_channel", ("/c", "cdr", 1)),
        ("add_message", (2, 3, b"", 3, 0)),
        ("add_message", (1, 4, bytes(20), 4, 7)),
    ]
    for chunk_size in range(400):
        ours, theirs = io.BytesIO(), io.BytesIO()
        expected = written(mcap_writer(theirs, chunk_size, CompressionType.NONE), calls, theirs)
        assert written(ChunkedMcapWriter(ours, chunk_size, CompressionType.NONE), calls, ours) == expected, chunk_size


@pytest.mark.parametrize(
    "calls",
    [
        [],
        [("register_schema", ("a/msg/B", "ros2msg", b"int32 x")), ("register_channel", ("/b", "cdr", 1))],
        [("add_metadata", ("atcrf", {"k": "v"}))],
    ],
    ids=["nothing", "registrations-only", "metadata-only"],
)
def test_files_without_messages_give_mcap_writers_bytes(calls: list[tuple[str, tuple]]) -> None:
    ours, theirs = io.BytesIO(), io.BytesIO()
    expected = written(mcap_writer(theirs, 100, CompressionType.ZSTD), calls, theirs)
    assert written(ChunkedMcapWriter(ours, 100, CompressionType.ZSTD), calls, ours) == expected


def mcap_writer_bytes(path: Path, compression: str, chunk_size: int) -> bytes:
    """The file mcap's Writer writes for the content of `path`: its header, its schemas and
    channels registered and its messages added in file order, its metadata added last, as McapSink
    calls its writer."""
    from mcap.records import Channel, DataEnd, Header, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    stream = io.BytesIO()
    writer = mcap_writer(stream, chunk_size, COMPRESSIONS[compression])
    metadata = []
    with open(path, "rb") as f:
        for record in StreamReader(f).records:
            if isinstance(record, Header):
                writer.start(profile=record.profile, library=record.library)
            elif isinstance(record, Schema):
                writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel):
                writer.register_channel(record.topic, record.message_encoding, record.schema_id, record.metadata)
            elif isinstance(record, Message):
                writer.add_message(
                    record.channel_id, record.log_time, record.data, record.publish_time, record.sequence
                )
            elif isinstance(record, Metadata):
                metadata.append(record)
            elif isinstance(record, DataEnd):
                break
    for record in metadata:
        writer.add_metadata(record.name, record.metadata)
    writer.finish()
    return stream.getvalue()


def write_with_sink(path: Path, session: Session, compression: str, chunk_size: int) -> None:
    """write_session_mcap's messages through a McapSink of other settings."""
    with open(path, "wb") as stream:
        sink = McapSink(stream, compression=compression, chunk_size=chunk_size)
        write_session_header(sink, session)
        write_session_frames(sink, session)
        sink.finish(session_metadata(session))


def summary(path: Path):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return make_reader(f).get_summary()


def assert_reads_back(path: Path, session: Session, capsys: pytest.CaptureFixture[str]) -> None:
    """mcap's reader (CRCs checked), read_session_mcap and `atcrf inspect` read `path` as `session`."""
    from mcap.stream_reader import StreamReader

    with open(path, "rb") as f:
        assert sum(1 for _ in StreamReader(f, validate_crcs=True).records) > 0
    back = read_session_mcap(path)
    assert back.info == session.info and back.ground_truth == session.ground_truth
    assert np.array_equal(back.stamps_ns, session.stamps_ns) and np.array_equal(
        back.joint_positions, session.joint_positions
    )
    assert main(["inspect", str(path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    frames = session.n_frames
    expected = {
        m.TOPIC_SESSION: 1,
        m.TOPIC_GROUND_TRUTH: int(session.ground_truth is not None),
        m.TOPIC_SKELETON: frames,
        m.TOPIC_OBJECTS: frames if session.n_objects else 0,
    }
    assert {t["topic"]: t["count"] for t in result["topics"]} == {t: c for t, c in expected.items() if c}
    assert result["session"]["frame_count"] == frames


def session_of(frames: int, objects: int) -> Session:
    if frames == 0:
        s = make_session(n=0, k=objects)
        s.ground_truth = None
        return s
    return make_session(n=frames, k=objects, seed=frames)


@pytest.mark.parametrize("frames,objects", [(0, 2), (1, 2), (40, 2), (25, 0)])
def test_session_files_are_mcap_writers_bytes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], frames: int, objects: int
) -> None:
    session = session_of(frames, objects)
    write_session_mcap(tmp_path / "s.mcap", session)
    from stages.session_mcap import CHUNK_SIZE

    assert (tmp_path / "s.mcap").read_bytes() == mcap_writer_bytes(tmp_path / "s.mcap", "zstd", CHUNK_SIZE)
    assert_reads_back(tmp_path / "s.mcap", session, capsys)


@pytest.mark.parametrize("compression", COMPRESSIONS)
def test_session_over_several_chunks_is_mcap_writers_bytes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], compression: str
) -> None:
    from rosbags.highlevel import AnyReader

    session = make_session(n=150, k=2, seed=3)
    path = tmp_path / "s.mcap"
    write_with_sink(path, session, compression, chunk_size=20_000)
    assert path.read_bytes() == mcap_writer_bytes(path, compression, 20_000)
    assert summary(path).statistics.chunk_count >= 5
    assert_reads_back(path, session, capsys)
    with AnyReader([path]) as reader:
        assert sum(1 for _ in reader.messages()) == 2 + 2 * session.n_frames


def test_annotated_file_is_mcap_writers_bytes(tmp_path: Path) -> None:
    from stages.session_mcap import CHUNK_SIZE

    session = synthetic_session(n=60, k=2)
    path = tmp_path / "a.mcap"
    counts = write_annotated_mcap(path, session, [detected(session, "full", "dp", seed=1)])
    assert path.read_bytes() == mcap_writer_bytes(path, "zstd", CHUNK_SIZE)
    assert summary(path).statistics.message_count == sum(counts.values())
