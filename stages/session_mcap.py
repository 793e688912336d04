"""The canonical session MCAP: write a Session, read one back.

A session MCAP is a ROS 2 recording (profile `ros2`, schemas `ros2msg`, messages CDR) with the
topics of schemas.messages, chunked with zstd, indexed, with statistics, summary and CRCs, and an
MCAP metadata record `atcrf` naming the producing version, the schema version and the source
digest. Writing is atomic: the file appears complete or not at all.
"""

from __future__ import annotations

import functools
import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import IO, cast

import numpy as np

from schemas import SCHEMA_VERSION
from schemas import messages as m
from schemas.cdr_batch import serialize_batch, stamp_fields
from schemas.vocab import N_JOINTS, N_ORIENTED_JOINTS
from stages.errors import InputError
from stages.fileio import atomic_output
from stages.recovery import DamagedInput, Recovery
from stages.salvage import BoundedFile, McapScan, check_mcap_bounds, mcap_records, mcap_recovery
from stages.session import (
    INSTRUCTION_KINDS,
    Instruction,
    Labeling,
    SegmentLabel,
    Session,
    SessionInfo,
    in_stamp_order,
)

CHUNK_SIZE = 4 * 1024 * 1024
METADATA_NAME = "atcrf"


@functools.cache
def atcrf_version() -> str:
    """The installed atcrf's version (looked up once: importlib.metadata scans the installed
    distributions on every call, and every MCAP written names it twice)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("atcrf")
    except PackageNotFoundError:
        return "0+unknown"


class McapSink:
    """Registers each ROS 2 type and topic once and writes the session file's messages, through
    ChunkedMcapWriter (mcap Writer's bytes at a fraction of its per-message cost)."""

    def __init__(self, stream, compression: str = "zstd", chunk_size: int = CHUNK_SIZE):
        from mcap.writer import CompressionType

        from stages.mcap_chunk_writer import ChunkedMcapWriter

        kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        self.writer = ChunkedMcapWriter(stream, chunk_size=chunk_size, compression=kind)
        self.writer.start(profile="ros2", library=f"atcrf {atcrf_version()}")
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, list[int]] = {}
        """topic -> [channel id, sequence number of its last message]"""

    def channel(self, topic: str, typename: str) -> int:
        return self._topic(topic, typename)[0]

    def _topic(self, topic: str, typename: str) -> list[int]:
        state = self._topics.get(topic)
        if state is None:
            if typename not in self._schemas:
                self._schemas[typename] = self.writer.register_schema(
                    name=typename, encoding="ros2msg", data=m.schema_text(typename).encode()
                )
            channel_id = self.writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=self._schemas[typename]
            )
            state = self._topics[topic] = [channel_id, 0]
        return state

    def write(self, topic: str, typename: str, stamp_ns: int, message) -> None:
        self.write_raw(topic, typename, stamp_ns, m.serialize(message, typename))

    def write_raw(self, topic: str, typename: str, stamp_ns: int, data: bytes) -> None:
        state = self._topic(topic, typename)
        state[1] += 1
        stamp = int(stamp_ns)
        self.writer.add_message(state[0], stamp, data, stamp, state[1])

    def write_raw_frames(
        self, topics: Sequence[tuple[str, str]], stamps_ns: Sequence[int], columns: Sequence[Sequence[bytes]]
    ) -> None:
        """Per frame i, one message on each (distinct topic, typename) of `topics` in turn, stamped
        stamps_ns[i], data columns[topic's position][i]: what write_raw would write message by
        message, at a fraction of its per-message cost."""
        if len(stamps_ns) == 0:
            return
        for (topic, typename), column in zip(topics, columns):  # registers each topic before its first message
            self.write_raw(topic, typename, stamps_ns[0], column[0])
        states = [self._topic(topic, typename) for topic, typename in topics]
        channels = [(channel_id, sequence, column) for (channel_id, sequence), column in zip(states, columns)]
        add_message = self.writer.add_message
        for i in range(1, len(stamps_ns)):
            stamp = int(stamps_ns[i])
            for channel_id, sequence, column in channels:
                add_message(channel_id, stamp, column[i], stamp, sequence + i)
        for state in states:
            state[1] += len(stamps_ns) - 1

    def finish(self, metadata: dict[str, str]) -> None:
        self.writer.add_metadata(METADATA_NAME, metadata)
        self.writer.finish()


def session_info_message(session: Session):
    info = session.info
    return m.msg_class(m.SESSION_INFO)(
        schema_version=SCHEMA_VERSION,
        session_id=info.session_id,
        subject=info.subject,
        activity=info.activity,
        object_ids=np.asarray(info.object_ids, dtype=np.uint32),
        object_types=list(info.object_types),
        source=info.source,
        source_digest=info.source_digest,
        rate_hz=float(info.rate_hz),
        frame_count=session.n_frames,
        first_frame=int(session.frames[0]) if session.n_frames else 0,
        last_frame=int(session.frames[-1]) if session.n_frames else 0,
        simulated=info.simulated,
        has_depth=info.has_depth,
        notes=list(info.notes),
    )


def labeling_message(labeling: Labeling, stamp_ns: int):
    Segment = m.msg_class(m.SEGMENT)
    return m.msg_class(m.SEGMENT_LABELS)(
        header=m.header(stamp_ns),
        method=labeling.method,
        segmentation=labeling.segmentation,
        activity=labeling.activity,
        object_ids=np.asarray(labeling.object_ids, dtype=np.uint32),
        segments=[
            Segment(
                start_frame=s.start_frame,
                end_frame=s.end_frame,
                sub_activity=s.sub_activity,
                affordances=list(s.affordances),
                score=float(s.score),
            )
            for s in labeling.segments
        ],
    )


def write_session_frames(sink: McapSink, session: Session, after_frame: Callable[[int], None] | None = None) -> None:
    """The per-frame topics (/skeleton, /objects) of a session, in frame order.

    `after_frame(i)`, when given, is called after frame position i is written, so that a writer
    adding its own per-frame topics (annotation) keeps every topic in time order.
    """
    n = session.n_frames
    if n == 0:  # nothing per frame (and the batch encoder's reshapes need rows)
        return
    common = {**stamp_fields(session.stamps_ns), "frame": session.frames}
    skeletons = serialize_batch(
        m.SKELETON,
        n,
        {
            **common,
            "tracked": session.tracked,
            "positions": session.joint_positions.reshape(n, -1),
            "position_confidence": session.joint_confidence,
            "orientations": session.joint_orientations.reshape(n, -1),
            "orientation_confidence": session.orientation_confidence,
        },
        {"header.frame_id": m.FRAME_ID},
    )
    objects = (
        serialize_batch(
            m.OBJECTS,
            n,
            {
                **common,
                "boxes": session.object_boxes.reshape(n, -1),
                "transforms": session.object_transforms.reshape(n, -1),
                "centroids": session.object_centroids.reshape(n, -1),
                "extents": session.object_extents.reshape(n, -1),
                "flags": session.object_flags,
            },
            {"header.frame_id": m.FRAME_ID, "ids": session.info.object_ids, "types": list(session.info.object_types)},
        )
        if session.n_objects
        else None
    )
    topics = [(m.TOPIC_SKELETON, m.SKELETON)]
    columns = [skeletons]
    if objects is not None:
        topics.append((m.TOPIC_OBJECTS, m.OBJECTS))
        columns.append(objects)
    stamps = session.stamps_ns.tolist()
    if after_frame is None:
        sink.write_raw_frames(topics, stamps, columns)
        return
    for i, stamp in enumerate(stamps):
        for (topic, typename), column in zip(topics, columns):
            sink.write_raw(topic, typename, stamp, column[i])
        after_frame(i)


def session_metadata(session: Session) -> dict[str, str]:
    return {
        "atcrf_version": atcrf_version(),
        "schema_version": str(SCHEMA_VERSION),
        "session_id": session.info.session_id,
        "source": session.info.source,
        "source_digest": session.info.source_digest,
        "simulated": "true" if session.info.simulated else "false",
        **recovery_metadata(session.info),
    }


def recovery_metadata(info: SessionInfo) -> dict[str, str]:
    """The metadata keys of a session read from a damaged recording (none for an intact one)."""
    if not info.recovered:
        return {}
    return {
        "recovered": "true",
        "dropped_messages": "" if info.dropped_messages is None else str(info.dropped_messages),
        "lost_seconds": "" if info.lost_seconds is None else repr(float(info.lost_seconds)),
    }


def session_start_ns(session: Session) -> int:
    """The stamp of the once-per-session messages: the first frame's, or 0 without frames."""
    return int(session.stamps_ns[0]) if session.n_frames else 0


def write_session_header(sink: McapSink, session: Session) -> None:
    """The once-per-session topics (/session, /labels/ground_truth when known)."""
    start = session_start_ns(session)
    sink.write(m.TOPIC_SESSION, m.SESSION_INFO, start, session_info_message(session))
    if session.ground_truth is not None:
        sink.write(m.TOPIC_GROUND_TRUTH, m.SEGMENT_LABELS, start, labeling_message(session.ground_truth, start))


def instruction_writer(sink: McapSink, session: Session) -> Callable[[int], None] | None:
    """An `after_frame` for write_session_frames that writes each of the session's instructions
    (/instructions) after the last frame stamped before it, so every topic stays in time order;
    None for a session without instructions (its file is then written as before they existed)."""
    if not session.instructions:
        return None
    pending = list(session.instructions)
    stamps = session.stamps_ns
    message_type = m.msg_class(m.INSTRUCTION)

    def after_frame(i: int) -> None:
        until = int(stamps[i + 1]) if i + 1 < len(stamps) else None
        while pending and (until is None or pending[0].stamp_ns < until):
            given = pending.pop(0)
            message = message_type(header=m.header(given.stamp_ns), kind=given.kind, object_id=given.object_id)
            sink.write(m.TOPIC_INSTRUCTIONS, m.INSTRUCTION, given.stamp_ns, message)

    return after_frame


def write_session_mcap(path: Path, session: Session) -> None:
    """Write `session` as a canonical session MCAP at `path`, atomically."""
    session.validate()
    with atomic_output(Path(path)) as tmp, open(tmp, "wb") as stream:
        sink = McapSink(stream)
        write_session_header(sink, session)
        write_session_frames(sink, session, instruction_writer(sink, session))
        sink.finish(session_metadata(session))


def labeling_from_message(msg) -> Labeling:
    return Labeling(
        method=msg.method,
        segmentation=msg.segmentation,
        activity=msg.activity,
        object_ids=tuple(int(x) for x in msg.object_ids),
        segments=tuple(
            SegmentLabel(
                start_frame=int(s.start_frame),
                end_frame=int(s.end_frame),
                sub_activity=s.sub_activity,
                affordances=tuple(s.affordances),
                # the math.nan object itself, so that unscored labelings compare equal (NaN != NaN)
                score=float(s.score) if not math.isnan(s.score) else math.nan,
            )
            for s in msg.segments
        ),
    )


def message_count(path: Path) -> int:
    """How many messages an MCAP file holds, from its summary when it has one, a damaged file's
    as far as a linear scan finds complete records (InputError when it does not open as MCAP
    and no message of it can be recovered)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
            if summary is not None and summary.statistics is not None:
                return summary.statistics.message_count
            stream.seek(0)
            return sum(1 for _ in make_reader(stream).iter_messages())
    except (McapError, OSError, ValueError, KeyError, EOFError, struct.error) as exc:
        scan = McapScan(size=path.stat().st_size) if path.is_file() else None
        if scan is not None:
            for _ in mcap_records(path, scan):
                pass
        if scan is None or not scan.messages:
            raise InputError(path, None, f"not a readable MCAP file: {exc}") from None
        return scan.messages


READ_ERRORS = (OSError, ValueError, KeyError, EOFError, struct.error)


def _session_messages(
    path: Path, topics: list[str]
) -> tuple[list[tuple[str, str, bytes]], dict[str, str], Recovery | None]:
    """(topic, schema name, data) of every message on `topics`, the `atcrf` metadata and, for a
    damaged file (cut, no summary, a chunk failing its CRC), the Recovery of a linear scan of
    every complete record before the damage."""
    from mcap.reader import SeekingReader
    from mcap.records import Channel, Message, Metadata, Schema

    check_mcap_bounds(path)
    size = path.stat().st_size
    try:
        with open(path, "rb") as raw:
            bounded = cast(IO[bytes], BoundedFile(raw, size))  # read, seek and tell are all the reader uses
            reader = SeekingReader(bounded, validate_crcs=True, record_size_limit=size)
            items: list[tuple[str, str, bytes]] = [
                (channel.topic, schema.name if schema else "", message.data)
                for schema, channel, message in reader.iter_messages(topics=topics)
            ]
            records = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
        return items, records.get(METADATA_NAME, {}), None
    except Exception as exc:  # mcap, zstd, lz4 and the OS raise many types for a damaged file
        failure: Exception = exc
    try:
        scan = McapScan(size=size)
        schemas: dict[int, str] = {}
        channels: dict[int, tuple[str, str]] = {}
        items = []
        metadata: dict[str, str] = {}
        for record in mcap_records(path, scan):
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                channels[record.id] = (record.topic, schemas.get(record.schema_id, ""))
            elif isinstance(record, Message) and channels.get(record.channel_id, ("",))[0] in topics:
                items.append((*channels[record.channel_id], record.data))
            elif isinstance(record, Metadata) and record.name == METADATA_NAME:
                metadata = dict(record.metadata)
    except READ_ERRORS:
        scan.damage = None
    if scan.damage is None or not items:
        raise InputError(path, None, f"not a readable MCAP file: {failure}") from None
    return items, metadata, mcap_recovery(path, scan)


def read_session_mcap(path: Path, strict: bool = False) -> Session:
    """Read a canonical session MCAP back into a Session (InputError when it is not one). A
    damaged file is read as far as valid, its losses in the SessionInfo, or refused when strict."""
    path = Path(path)
    info_msg = None
    ground_truth = None
    skeletons: list = []
    objects: list = []
    instructions: list[Instruction] = []
    wanted = sorted({m.TOPIC_SESSION, m.TOPIC_GROUND_TRUTH, m.TOPIC_SKELETON, m.TOPIC_OBJECTS, m.TOPIC_INSTRUCTIONS})
    items, metadata, recovery = _session_messages(path, wanted)
    if recovery is not None and strict:
        raise DamagedInput(path, recovery.damage)
    for index, (topic, typename, data) in enumerate(items):
        try:
            msg = m.deserialize(data, typename)
        except Exception as exc:  # rosbags raises several types for bad CDR
            raise InputError(path, f"message {index} on {topic}", f"cannot decode {typename}: {exc}") from None
        if topic == m.TOPIC_SESSION:
            info_msg = msg
        elif topic == m.TOPIC_GROUND_TRUTH:
            ground_truth = labeling_from_message(msg)
        elif topic == m.TOPIC_SKELETON:
            skeletons.append(msg)
        elif topic == m.TOPIC_INSTRUCTIONS:
            if msg.kind not in INSTRUCTION_KINDS:
                raise InputError(
                    path, f"message {index} on {topic}", f"unknown kind {msg.kind!r}", " or ".join(INSTRUCTION_KINDS)
                )
            instructions.append(Instruction(m.nanoseconds(msg.header.stamp), str(msg.kind), int(msg.object_id)))
        else:
            objects.append(msg)
    if info_msg is None:
        raise InputError(path, m.TOPIC_SESSION, "no session info message", "a session MCAP written by atcrf convert")
    info = SessionInfo(
        session_id=info_msg.session_id,
        subject=info_msg.subject,
        activity=info_msg.activity,
        object_ids=tuple(int(x) for x in info_msg.object_ids),
        object_types=tuple(info_msg.object_types),
        source=info_msg.source,
        source_digest=info_msg.source_digest,
        rate_hz=float(info_msg.rate_hz),
        simulated=bool(info_msg.simulated),
        has_depth=bool(info_msg.has_depth),
        notes=tuple(info_msg.notes),
        instructions=in_stamp_order(instructions),
    )
    if recovery is not None:  # a frame's messages cut apart: only whole frames are kept
        skeletons = skeletons[: len(objects)] if info.object_ids else skeletons
        objects = objects[: len(skeletons)]
        if ground_truth is not None and skeletons:
            last = int(skeletons[-1].frame)
            ground_truth = replace(
                ground_truth,
                segments=tuple(
                    replace(seg, end_frame=min(seg.end_frame, last))
                    for seg in ground_truth.segments
                    if seg.start_frame <= last
                ),
            )
        info = replace(
            info,
            notes=(*info.notes, recovery.line()),
            recovered=True,
            dropped_messages=recovery.dropped_messages,
            lost_seconds=recovery.lost_seconds,
        )
    elif metadata.get("recovered") == "true":  # written from a damaged recording
        dropped, lost = metadata.get("dropped_messages", ""), metadata.get("lost_seconds", "")
        info = replace(
            info,
            recovered=True,
            dropped_messages=int(dropped) if dropped else None,
            lost_seconds=float(lost) if lost else None,
        )
    n, k = len(skeletons), len(info.object_ids)
    if k and len(objects) != n:
        raise InputError(
            path, m.TOPIC_OBJECTS, f"{len(objects)} object messages for {n} skeleton messages", "one per frame"
        )

    def stack(msgs: list, field: str, shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
        if not msgs:
            return np.zeros((0, *shape), dtype=dtype)
        return np.stack([np.asarray(getattr(x, field), dtype=dtype) for x in msgs]).reshape(len(msgs), *shape)

    session = Session(
        info=info,
        frames=np.array([s.frame for s in skeletons], dtype=np.int64),
        stamps_ns=np.array(
            [s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec for s in skeletons], dtype=np.int64
        ),
        tracked=np.array([s.tracked for s in skeletons], dtype=bool),
        joint_positions=stack(skeletons, "positions", (N_JOINTS, 3)),
        joint_confidence=stack(skeletons, "position_confidence", (N_JOINTS,)),
        joint_orientations=stack(skeletons, "orientations", (N_ORIENTED_JOINTS, 9)),
        orientation_confidence=stack(skeletons, "orientation_confidence", (N_ORIENTED_JOINTS,)),
        object_boxes=stack(objects, "boxes", (k, 4)) if k else np.zeros((n, 0, 4)),
        object_transforms=stack(objects, "transforms", (k, 6)) if k else np.zeros((n, 0, 6)),
        object_centroids=stack(objects, "centroids", (k, 3)) if k else np.zeros((n, 0, 3)),
        object_extents=stack(objects, "extents", (k, 3)) if k else np.zeros((n, 0, 3)),
        object_flags=stack(objects, "flags", (k,), np.uint8) if k else np.zeros((n, 0), np.uint8),
        ground_truth=ground_truth,
    )
    session.validate()
    return session
