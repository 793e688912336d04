"""What a recording holds: topics, schema names, encodings, counts, time range, session info.

Reads any MCAP file, ROS 1 bag or ROS 2 bag folder, ours or not. Messages are counted by
iterating them (not decoded), and the counts a summary or metadata.yaml claims are compared with
what was iterated: a difference is reported in `notes`, never hidden. A ROS 2 folder whose
storage files are MCAP is read through those files, since a folder's metadata.yaml can declare
QoS settings that make a reader skip every message.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from schemas import messages as m
from stages.errors import InputError
from stages.recovery import Recovery
from stages.salvage import salvage_log

MCAP_MAGIC = b"\x89MCAP"
ROS1_MAGIC = b"#ROSBAG V2.0"


@dataclass(frozen=True)
class TopicSummary:
    topic: str
    schema: str
    encoding: str
    count: int


@dataclass
class Inspection:
    path: Path
    kind: str  # "mcap", "ros1 bag", "ros2 bag"
    topics: list[TopicSummary]
    start_ns: int | None
    end_ns: int | None
    session: dict | None = None
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    recovery: Recovery | None = None  # damaged: what a conversion would keep and lose

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics)

    def to_json(self) -> dict:
        return {
            "path": str(self.path),
            "kind": self.kind,
            "topics": [dataclasses.asdict(t) for t in self.topics],
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "message_count": self.message_count,
            "session": self.session,
            "metadata": self.metadata,
            "notes": self.notes,
            "damage": dataclasses.asdict(self.recovery) if self.recovery is not None else None,
        }


class _Tally:
    """Counts and time range per (topic, schema, encoding) while iterating messages."""

    def __init__(self) -> None:
        self.counts: Counter[tuple[str, str, str]] = Counter()
        self.start: int | None = None
        self.end: int | None = None

    def declare(self, key: tuple[str, str, str]) -> None:
        self.counts.setdefault(key, 0)

    def add(self, key: tuple[str, str, str], stamp_ns: int) -> None:
        self.counts[key] += 1
        self.start = stamp_ns if self.start is None else min(self.start, stamp_ns)
        self.end = stamp_ns if self.end is None else max(self.end, stamp_ns)

    def topics(self) -> list[TopicSummary]:
        return [TopicSummary(t, s, e, n) for (t, s, e), n in sorted(self.counts.items())]


def plain(value: Any) -> Any:
    """A decoded ROS message as JSON-ready Python values."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if dataclasses.is_dataclass(value):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value) if not f.name.startswith("__")}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _inspect_mcap(path: Path, tally: _Tally) -> tuple[dict | None, dict[str, dict[str, str]], int | None]:
    """Count an MCAP file's messages; its session info (if ours), metadata and claimed count."""
    from mcap.reader import make_reader

    session_data = None
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        if summary is not None:
            for channel in summary.channels.values():
                schema = summary.schemas.get(channel.schema_id)
                tally.declare((channel.topic, schema.name if schema else "", channel.message_encoding))
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            name = schema.name if schema else ""
            tally.add((channel.topic, name, channel.message_encoding), message.log_time)
            if session_data is None and channel.topic == m.TOPIC_SESSION and name == m.SESSION_INFO:
                session_data = message.data
        metadata = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
    claimed = summary.statistics.message_count if summary is not None and summary.statistics else None
    session = plain(m.deserialize(session_data, m.SESSION_INFO)) if session_data is not None else None
    return session, metadata, claimed


def _ros1_name(msgtype: str) -> str:
    return msgtype.replace("/msg/", "/")


def _inspect_with_rosbags(path: Path, tally: _Tally, ros1: bool) -> int:
    """Count a ROS 1 bag's (or a ROS 2 folder's) messages with rosbags; the claimed count."""
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:

        def key(conn) -> tuple[str, str, str]:
            if ros1:
                return conn.topic, _ros1_name(conn.msgtype), "ros1"
            return conn.topic, conn.msgtype, getattr(conn.ext, "serialization_format", "cdr")

        for conn in reader.connections:
            tally.declare(key(conn))
        for conn, stamp, _ in reader.messages():
            tally.add(key(conn), stamp)
        return sum(c.msgcount for c in reader.connections)


def _ros2_claimed(path: Path) -> int:
    """The message count a ROS 2 folder's metadata.yaml claims."""
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        return sum(c.msgcount for c in reader.connections)


def inspect_file(path: Path) -> Inspection:
    """Inspect an MCAP file, a ROS 1 bag or a ROS 2 bag folder; InputError when unreadable. A
    damaged one (stages.salvage) is reported as such, with what reading it would keep (the
    counts are those of its intact part) and lose."""
    path = Path(path)
    with tempfile.TemporaryDirectory(prefix="atcrf-inspect-") as work:
        try:
            salvaged = salvage_log(path, Path(work)) if path.exists() else None
        except Exception:  # what the salvage cannot read, the plain inspection names below
            salvaged = None
        if salvaged is None:
            return _inspect_intact(path)
        inspection = _inspect_intact(salvaged[0])
    inspection.path, inspection.recovery = path, salvaged[1]
    inspection.kind = "ros2 bag" if path.is_dir() else inspection.kind
    inspection.notes.insert(0, salvaged[1].line())
    return inspection


def _inspect_intact(path: Path) -> Inspection:
    tally = _Tally()
    notes: list[str] = []
    session: dict | None = None
    metadata: dict[str, dict[str, str]] = {}
    claimed: int | None
    try:
        if path.is_dir():
            kind = "ros2 bag"
            storage = sorted(path.glob("*.mcap"))
            if storage:
                claimed = _ros2_claimed(path)
                for part in storage:
                    _inspect_mcap(part, tally)
                notes.append(f"read through its storage files {', '.join(p.name for p in storage)}")
            else:
                claimed = _inspect_with_rosbags(path, tally, ros1=False)
        else:
            with open(path, "rb") as stream:
                head = stream.read(len(ROS1_MAGIC))
            if head.startswith(MCAP_MAGIC):
                kind = "mcap"
                session, metadata, claimed = _inspect_mcap(path, tally)
            elif head.startswith(ROS1_MAGIC):
                kind = "ros1 bag"
                claimed = _inspect_with_rosbags(path, tally, ros1=True)
            else:
                raise InputError(
                    path, None, "neither an MCAP file nor a ROS bag", "an MCAP file, a ROS 1 .bag or a ROS 2 bag folder"
                )
    except InputError:
        raise
    except Exception as exc:  # mcap, rosbags and the OS raise many types for unreadable files
        raise InputError(
            path,
            None,
            f"unreadable: {type(exc).__name__}: {exc}".rstrip(": "),
            "an MCAP file, a ROS 1 .bag or a ROS 2 bag folder",
        ) from None
    inspection = Inspection(path, kind, tally.topics(), tally.start, tally.end, session, metadata, notes)
    if claimed is not None and claimed != inspection.message_count:
        notes.append(
            f"its {'metadata' if kind == 'ros2 bag' else 'summary'} claims {claimed} messages, "
            f"{inspection.message_count} were read"
        )
    return inspection


def format_inspection(inspection: Inspection) -> str:
    """Human-readable text of an inspection."""
    lines = [f"{inspection.path}: {inspection.kind}, {inspection.message_count} messages"]
    if inspection.start_ns is not None and inspection.end_ns is not None:  # both set by the first message
        span = (inspection.end_ns - inspection.start_ns) / 1e9
        lines.append(f"time: {inspection.start_ns} .. {inspection.end_ns} ns ({span:.3f} s)")
    width = max((len(t.topic) for t in inspection.topics), default=5)
    for t in inspection.topics:
        lines.append(f"  {t.topic:<{width}}  {t.count:>8}  {t.schema} ({t.encoding})")
    if inspection.session is not None:
        s = inspection.session
        lines.append(
            f"session {s['session_id']}: {s['subject']} {s['activity']}, "
            f"{s['frame_count']} frames at {s['rate_hz']:g} Hz, "
            f"objects {', '.join(f'{i}:{t}' for i, t in zip(s['object_ids'], s['object_types'])) or 'none'}, "
            f"source {s['source']}{' (simulated)' if s['simulated'] else ''}, depth {'yes' if s['has_depth'] else 'no'}"
        )
        lines += [f"  note: {n}" for n in s["notes"]]
    lines += [f"note: {n}" for n in inspection.notes]
    return "\n".join(lines)
