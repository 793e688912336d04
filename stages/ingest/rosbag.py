"""Robot Kinect logs to a Session: a ROS1 .bag, a ROS 2 bag directory (sqlite3 or MCAP storage),
or a bare .mcap / .db3 file, read with rosbags.

The skeleton comes from openni_tracker's /tf frames (stages.ingest.openni_tf: the convention, and
why positions copy over unchanged); objects from vision_msgs/Detection3DArray on /objects, or from
tf frames named in the profile (stages.ingest.rosbag_profile); ground-truth segment labels, when
the log has them, from an atcrf_msgs/SegmentLabels topic.

A frame is one complete set of the 15 joint transforms of the followed user at one stamp (the
transforms of a frame carry stamps microseconds apart, so they are grouped within a tolerance);
frames are numbered 1..N and keep the log's stamps. Real logs are untidy; what is done about each
kind, and counted in the ConversionReport:
- clock jumps: the header stamp against the bag's receive time steps by more than
  `timing.clock_jump_s` and stays there. The stamps after a jump of the header clock are moved
  back onto the clock before it, so that time stays continuous (reported with their size); a jump
  of the recorder's clock alone changes no stamp and is reported only.
- out-of-order transforms: counted (a stamp earlier than one already received from the same
  user), then sorted by stamp.
- duplicate transforms (same joint and user at the same stamp, or twice within one frame): the
  first received is kept, the rest dropped.
- incomplete frames (some joints missing): dropped, counted; they become part of a gap.
- tracker losses: a step between frames longer than `timing.gap_factor` periods is a gap. Gaps are
  filled with frames at the nominal period marked tracked = False, NaN positions and orientations,
  zero confidence: never interpolated. The nominal rate is --rate, else the median frame step.
- several users: --user N, else the user tracked longest; a user id that starts within
  `timing.reacquire_s` after another stops and within `timing.reacquire_distance_m` of its last
  torso position is the same person re-acquired under a new id, and is followed.
Ground-truth segments count frames from their message's header stamp at the nominal rate; they
are renumbered to the session's frames (which start at the first complete skeleton frame).

A damaged log (cut short, its index or summary missing, a chunk failing its CRC, sqlite pages
missing) is read as far as valid through a repaired copy (stages.salvage); the Recovery
in report.recovery says what was kept and lost, or with strict it is refused (DamagedInput).
Refused (InputError, nothing written): an empty log, one without /tf or without skeleton frames
(the message lists the tf frames found and the pattern expected), damage the salvage does not
see, and a log that yields fewer messages than its index or metadata claims.
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from schemas.messages import FLAG_CENTROID, FLAG_EXTENT, FLAG_LOST, TOPIC_INSTRUCTIONS
from schemas.vocab import JOINT_INDEX, N_JOINTS, N_ORIENTED_JOINTS, OBJECT_TYPES
from stages.errors import InputError
from stages.fileio import sha256_files
from stages.ingest import ros_types
from stages.ingest.openni_tf import quaternion_to_matrix
from stages.ingest.rosbag_profile import RosbagProfile
from stages.ingest.tf_decode import decode_tf
from stages.recovery import DamagedInput, Recovery
from stages.salvage import salvage_log
from stages.session import (
    INSTRUCTION_KINDS,
    Instruction,
    Labeling,
    Session,
    SessionInfo,
    empty_object_arrays,
    in_stamp_order,
)
from stages.session_mcap import labeling_from_message, write_session_mcap

SOURCE = "rosbag"
BAG_SUFFIXES = (".bag", ".mcap", ".db3")
TF_TYPES = (ros_types.TF_MESSAGE, ros_types.TF_MESSAGE_ROS1)
MEDIAN_WINDOW = 15  # rows; a clock level must hold this long to count (out-of-order rows do not)
FRAMES_LISTED = 12  # tf frames named in a refusal message
ORIENTATION_NOTE = (
    "orientations: the tf rotation of each joint frame as a 3x3 matrix (joint frame -> canonical), row-major"
)


@dataclass
class ConversionReport:
    """What the conversion found and did, for the command's summary and the session's notes."""

    path: Path
    messages_claimed: int = 0  # what the bag's index or metadata says, over the topics read
    messages_read: int = 0
    skeleton_transforms: int = 0
    users: dict[int, int] = field(default_factory=dict)  # user id -> complete frames
    followed: tuple[int, ...] = ()  # user ids followed, in order
    chosen_by: str = "longest"  # or "--user"
    user_changes: list[tuple[int, int, float]] = field(default_factory=list)  # (old, new, seconds into the log)
    out_of_order: int = 0
    duplicates: int = 0
    incomplete_frames: int = 0
    gaps: list[tuple[int, int]] = field(default_factory=list)  # (first missing frame, frames missing)
    clock_jumps: list[tuple[float, float]] = field(default_factory=list)  # (seconds into the log, jump s)
    recorder_clock_jumps: int = 0
    frames: int = 0
    rate_hz: float = 0.0
    rate_from: str = "estimated"  # or "--rate"
    detections: int = 0
    detections_ignored: dict[str, int] = field(default_factory=dict)  # reason -> count
    objects: int = 0
    ground_truth: str = "none"  # "simulated", "annotated" or "none"
    notes: list[str] = field(default_factory=list)
    recovery: Recovery | None = None  # a damaged log read as far as valid

    @property
    def lost_frames(self) -> int:
        return sum(count for _, count in self.gaps)

    def ignore(self, reason: str, count: int = 1) -> None:
        if count:
            self.detections_ignored[reason] = self.detections_ignored.get(reason, 0) + count

    def summary_lines(self) -> list[str]:
        """One line per finding; what `atcrf convert rosbag` prints and the session keeps as notes."""
        users = ", ".join(f"{u} ({n} frames)" for u, n in sorted(self.users.items()))
        chain = " -> ".join(str(u) for u in self.followed)
        lines = [] if self.recovery is None else [self.recovery.line()]
        lines += [
            f"messages read: {self.messages_read} of {self.messages_claimed} claimed on the topics used",
            f"users tracked: {users}; followed {chain} "
            f"({'given by --user' if self.chosen_by == '--user' else 'tracked longest'})",
            f"frames: {self.frames} at {self.rate_hz:.3f} Hz ({self.rate_from}), "
            f"{self.lost_frames} marked lost in {len(self.gaps)} gaps",
            f"tf transforms: {self.skeleton_transforms} skeleton, {self.out_of_order} out of order (sorted), "
            f"{self.duplicates} duplicates (dropped), {self.incomplete_frames} incomplete frames (dropped)",
        ]
        for old, new, at in self.user_changes:
            lines.append(f"user id changed {old} -> {new} after a loss at {at:.3f} s (followed)")
        for at, jump in self.clock_jumps:
            lines.append(f"clock jump of {jump:+.3f} s at {at:.3f} s (later stamps moved back onto the earlier clock)")
        if self.recorder_clock_jumps:
            lines.append(f"recorder clock jumps: {self.recorder_clock_jumps} (stamps unchanged)")
        ignored = ", ".join(f"{n} {why}" for why, n in sorted(self.detections_ignored.items()))
        lines.append(
            f"objects: {self.objects} from {self.detections} detections" + (f"; ignored {ignored}" if ignored else "")
        )
        lines.append(f"ground truth: {self.ground_truth}")
        return lines + self.notes


@dataclass
class _Rows:
    """Transforms and detections as received, in bag-time order (one row each)."""

    skeleton: dict[str, list] = field(
        default_factory=lambda: {k: [] for k in ("stamp", "log", "user", "joint", "pos", "quat")}
    )
    object_tf: dict[str, list] = field(default_factory=lambda: {k: [] for k in ("stamp", "log", "key", "type", "pos")})
    detections: dict[str, list] = field(
        default_factory=lambda: {k: [] for k in ("stamp", "log", "key", "type", "pos", "size")}
    )
    other_frames: dict[str, str] = field(default_factory=dict)  # child -> parent, frames not of the skeleton
    ground_truth: Labeling | None = None
    ground_truth_stamp: int = 0  # the labels' frame 1 is at this stamp
    simulated: bool = False
    instructions: list[tuple[int, int, Instruction]] = field(default_factory=list)  # (stamp, bag time, as given)


# ---------------------------------------------------------------------------------------------
# Reading the bag


def bag_files(path: Path) -> list[Path]:
    """The files a log consists of (for its digest), or InputError when it is not a log."""
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise InputError(
                path, None, "a directory without metadata.yaml", "a ROS 2 bag directory, or a .bag, .mcap or .db3 file"
            )
        return sorted(p for p in path.iterdir() if p.is_file())
    if not path.exists():
        raise InputError(path, None, "no such file or directory")
    if path.suffix not in BAG_SUFFIXES:
        raise InputError(
            path,
            None,
            f"unknown log type {path.suffix or '(no suffix)'}",
            "a ROS 2 bag directory, or a .bag, .mcap or .db3 file",
        )
    return [path]


def _open_reader(path: Path):
    from rosbags.highlevel import AnyReader

    reader = AnyReader([path], default_typestore=ros_types.ros2_typestore())
    try:
        reader.open()
    except Exception as exc:  # rosbags raises its own error types per storage; all mean unreadable
        raise InputError(path, None, f"not a readable ROS bag: {exc}") from None
    return reader


def message_count(path: Path) -> int:
    """How many messages a log holds, a damaged one as far as it is valid (stages.salvage;
    InputError when it does not open as a ROS bag and nothing of it can be recovered)."""
    try:
        reader = _open_reader(path)
    except InputError:
        with tempfile.TemporaryDirectory(prefix="atcrf-salvage-") as work:
            salvaged = salvage_log(path, Path(work))
        if salvaged is None:
            raise
        return salvaged[1].messages_read
    try:
        return reader.message_count
    finally:
        reader.close()


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _transform_tuple(tr: Any) -> tuple:
    """A decoded geometry_msgs/TransformStamped in the form of stages.ingest.tf_decode."""
    t, r = tr.transform.translation, tr.transform.rotation
    return (_stamp_ns(tr.header), tr.header.frame_id, tr.child_frame_id, (t.x, t.y, t.z), (r.x, r.y, r.z, r.w))


class _TfClassifier:
    """Child frame -> ('joint', user, joint index), ('object', key, type) or None, cached per name."""

    def __init__(self, profile: RosbagProfile):
        self.parents = {p.lstrip("/") for p in profile.skeleton.parent_frames}
        self.joint_re = re.compile(profile.skeleton.joint_frame)
        self.joints = {name: JOINT_INDEX[cad] for name, cad in profile.skeleton.joints.items()}
        self.object_re = re.compile(profile.objects.tf_frame) if profile.objects.tf_frame else None
        self.class_map = profile.objects.class_map
        self.cache: dict[tuple[str, str], tuple | None] = {}

    def classify(self, parent: str, child: str) -> tuple | None:
        key = (parent, child)
        if key not in self.cache:
            self.cache[key] = self._classify(parent.lstrip("/"), child.lstrip("/"))
        return self.cache[key]

    def _classify(self, parent: str, child: str) -> tuple | None:
        if parent not in self.parents:
            return None
        m = self.joint_re.match(child)
        if m and m.group("joint") in self.joints:
            return ("joint", int(m.group("user")), self.joints[m.group("joint")])
        if self.object_re is not None:
            m = self.object_re.match(child)
            if m:
                return ("object", m.group("id"), self.class_map.get(m.group("type"), m.group("type")))
        return None


def _read_rows(path: Path, reader, profile: RosbagProfile, report: ConversionReport) -> _Rows:
    """Decode the topics the conversion uses; refuse a log that has none of what it needs."""
    if reader.message_count == 0:
        raise InputError(
            path, None, "the log holds no messages", "a robot log with openni_tracker skeleton frames on /tf"
        )
    tf_topics = set(profile.skeleton.topics)
    tf_conns = [c for c in reader.connections if c.topic in tf_topics and c.msgtype in TF_TYPES]
    if not tf_conns:
        found = ", ".join(sorted({f"{c.topic} [{c.msgtype}]" for c in reader.connections})) or "none"
        wanted = " or ".join(sorted(tf_topics))
        raise InputError(
            path,
            None,
            f"no {wanted} topic; topics found: {found}",
            f"{wanted} as tf2_msgs/msg/TFMessage or tf/msg/tfMessage",
        )
    det_conns = [
        c for c in reader.connections if c.topic == profile.objects.topic and c.msgtype == ros_types.DETECTION3D_ARRAY
    ]
    gt_conns = [
        c for c in reader.connections if c.topic in profile.ground_truth.topics and c.msgtype.endswith("/SegmentLabels")
    ]
    instruction_conns = [
        c for c in reader.connections if c.topic == TOPIC_INSTRUCTIONS and c.msgtype.endswith("/Instruction")
    ]
    connections = tf_conns + det_conns + gt_conns + instruction_conns
    report.messages_claimed = sum(c.msgcount for c in connections)
    classify = _TfClassifier(profile).classify
    rows = _Rows()
    sk, ot, det = rows.skeleton, rows.object_tf, rows.detections
    read = 0
    ros1 = not reader.is2

    def decode(index: int, conn, raw) -> Any:
        try:
            return reader.deserialize(raw, conn.msgtype)
        except Exception as exc:  # a message that does not match its definition
            raise InputError(path, f"message {index} on {conn.topic}", f"cannot decode {conn.msgtype}: {exc}") from None

    for index, (conn, log_ns, raw) in enumerate(_messages(path, reader, connections)):
        read += 1
        if conn.msgtype in TF_TYPES:
            transforms = decode_tf(raw, ros1)
            if transforms is None:
                transforms = [_transform_tuple(tr) for tr in decode(index, conn, raw).transforms]
            for stamp, parent, child, t, r in transforms:
                kind = classify(parent, child)
                if kind is None:
                    rows.other_frames.setdefault(child.lstrip("/"), parent.lstrip("/"))
                elif kind[0] == "joint":
                    sk["stamp"].append(stamp)
                    sk["log"].append(log_ns)
                    sk["user"].append(kind[1])
                    sk["joint"].append(kind[2])
                    sk["pos"].append(t)
                    sk["quat"].append(r)
                else:
                    for name, value in zip(
                        ("stamp", "log", "key", "type", "pos"), (stamp, log_ns, kind[1], kind[2], t)
                    ):
                        ot[name].append(value)
            continue
        msg = decode(index, conn, raw)
        if conn in det_conns:
            _read_detections(msg, log_ns, det)
        elif conn in instruction_conns:
            if msg.kind not in INSTRUCTION_KINDS:
                raise InputError(
                    path,
                    f"message {index} on {conn.topic}",
                    f"unknown kind {msg.kind!r}",
                    " or ".join(INSTRUCTION_KINDS),
                )
            stamp = _stamp_ns(msg.header)
            rows.instructions.append((stamp, log_ns, Instruction(stamp, str(msg.kind), int(msg.object_id))))
        else:
            rows.ground_truth = labeling_from_message(msg)
            rows.ground_truth_stamp = _stamp_ns(msg.header)
            rows.simulated = conn.topic in profile.ground_truth.simulated_topics
    report.messages_read = read
    if read < report.messages_claimed:  # a damaged file, or (ROS 2) metadata that does not fit the storage
        hint = "; try the storage file itself" if path.is_dir() and read == 0 else ""
        raise InputError(
            path,
            None,
            f"the log claims {report.messages_claimed} messages on the topics used but only {read} could be read{hint}",
            "a complete log",
        )
    if not sk["stamp"]:
        raise InputError(path, "/tf", _no_skeleton_problem(rows.other_frames), _skeleton_expectation(profile))
    return rows


def _messages(path: Path, reader, connections: list) -> Iterator[tuple[Any, int, bytes]]:
    """reader.messages(), with a damaged chunk or record reported as bad input."""
    messages = reader.messages(connections=connections)
    index = 0
    while True:
        try:
            item = next(messages)
        except StopIteration:
            return
        except Exception as exc:  # rosbags, lz4 and zstd each raise their own types for damaged data
            raise InputError(path, f"message {index}", f"cannot read the log past this message: {exc}") from None
        yield item
        index += 1


def _read_detections(msg: Any, log_ns: int, det: dict[str, list]) -> None:
    """vision_msgs Detection3DArray of either layout (ROS1 Noetic or ROS 2), one row per detection."""
    array_stamp = _stamp_ns(msg.header)
    for d in msg.detections:
        if not d.results:
            continue
        hypothesis = d.results[0]
        if hasattr(hypothesis, "hypothesis"):  # ROS 2: class_id string, tracking id in Detection3D.id
            object_class, key = hypothesis.hypothesis.class_id, d.id
        else:  # ROS1: class as an integer id, tracking id in tracking_id
            object_class, key = int(hypothesis.id), getattr(d, "tracking_id", "")
        c, s = d.bbox.center.position, d.bbox.size
        stamp = _stamp_ns(d.header) or array_stamp
        for name, value in zip(
            ("stamp", "log", "key", "type", "pos", "size"),
            (stamp, log_ns, key, object_class, (c.x, c.y, c.z), (s.x, s.y, s.z)),
        ):
            det[name].append(value)


def _no_skeleton_problem(other_frames: dict[str, str]) -> str:
    if not other_frames:
        return "no skeleton frames on /tf (the tf messages hold no transforms)"
    names = sorted(other_frames)
    listed = ", ".join(f"{c} (parent {other_frames[c]})" for c in names[:FRAMES_LISTED])
    more = f" and {len(names) - FRAMES_LISTED} more" if len(names) > FRAMES_LISTED else ""
    return f"no skeleton frames on /tf; tf frames found: {listed}{more}"


def _skeleton_expectation(profile: RosbagProfile) -> str:
    joints = "|".join(profile.skeleton.joints)
    parents = " or ".join(profile.skeleton.parent_frames)
    return f"child frames matching {profile.skeleton.joint_frame} with joint in {joints} (e.g. head_1), under {parents}"


# ---------------------------------------------------------------------------------------------
# Cleaning the transforms


def correct_clock_jumps(
    stamp: np.ndarray, log: np.ndarray, threshold_ns: int
) -> tuple[np.ndarray, list[tuple[int, int]], int]:
    """Stamps moved back onto one continuous clock, the header clock jumps (bag time, size ns),
    and the number of recorder clock jumps.

    The offset stamp - bag time is constant but for latency, except across a clock jump. A median
    over MEDIAN_WINDOW rows gives its level without the one-off rows that arrive late; each row is
    then assigned to the nearest level, so a late row across a jump keeps its own clock.
    """
    offset = stamp - log
    if len(offset) < 2:
        return stamp, [], 0
    half = MEDIAN_WINDOW // 2
    padded = np.pad(offset, half, mode="edge")
    level = np.median(np.lib.stride_tricks.sliding_window_view(padded, MEDIAN_WINDOW), axis=1).astype(np.int64)
    steps = np.flatnonzero(np.abs(np.diff(level)) > threshold_ns) + 1
    # Each level's value: the median of its own rows (the filter is inexact at a step).
    bounds = np.concatenate([[0], steps, [len(offset)]])
    levels = [int(np.median(offset[lo:hi])) for lo, hi in zip(bounds[:-1], bounds[1:])]
    jumps: list[tuple[int, int]] = []
    recorder = 0
    corrections = [0]
    for k, i in enumerate(steps, start=1):
        size = levels[k] - levels[k - 1]
        if np.abs(np.diff(log[max(i - half, 0) : i + half + 1])).max() > threshold_ns:  # the recorder's clock jumped
            recorder += 1
            corrections.append(corrections[-1])
        else:
            jumps.append((int(log[i]), size))
            corrections.append(corrections[-1] + size)
    nearest = np.argmin(np.abs(offset[:, None] - np.asarray(levels, dtype=np.int64)[None, :]), axis=1)
    return stamp - np.asarray(corrections, dtype=np.int64)[nearest], jumps, recorder


@dataclass
class _UserFrames:
    stamps: np.ndarray  # (F,) int64
    positions: np.ndarray  # (F, 15, 3)
    quaternions: np.ndarray  # (F, 15, 4)


def _frames_by_user(sk: dict[str, np.ndarray], tolerance_ns: int, report: ConversionReport) -> dict[int, _UserFrames]:
    """Group each user's transforms into complete frames; count duplicates, out-of-order, incomplete."""
    stamp, user, joint = sk["stamp"], sk["user"], sk["joint"]
    received = np.arange(len(stamp))
    # Exact duplicates: same user, joint and stamp; keep the first received.
    order = np.lexsort((received, stamp, joint, user))
    same = (np.diff(user[order]) == 0) & (np.diff(joint[order]) == 0) & (np.diff(stamp[order]) == 0)
    keep = np.ones(len(stamp), dtype=bool)
    keep[order[1:][same]] = False
    report.duplicates += int((~keep).sum())
    frames: dict[int, _UserFrames] = {}
    for u in np.unique(user):
        rows = np.flatnonzero(keep & (user == u))  # in bag-time order
        s = stamp[rows]
        report.out_of_order += int((s[1:] < np.maximum.accumulate(s)[:-1]).sum())
        rows = rows[np.argsort(s, kind="stable")]
        s = stamp[rows]
        group = np.concatenate([[0], np.cumsum(np.diff(s) > tolerance_ns)])
        n_groups = int(group[-1]) + 1
        j = joint[rows]
        # A joint twice in one frame: keep the first by stamp.
        first = np.ones(len(rows), dtype=bool)
        by_slot = np.lexsort((np.arange(len(rows)), j, group))
        repeat = (np.diff(group[by_slot]) == 0) & (np.diff(j[by_slot]) == 0)
        first[by_slot[1:][repeat]] = False
        report.duplicates += int((~first).sum())
        rows, group, j = rows[first], group[first], j[first]
        count = np.bincount(group, minlength=n_groups)
        complete = count == N_JOINTS
        report.incomplete_frames += int((~complete).sum())
        positions = np.full((n_groups, N_JOINTS, 3), np.nan)
        quaternions = np.full((n_groups, N_JOINTS, 4), np.nan)
        positions[group, j] = sk["pos"][rows]
        quaternions[group, j] = sk["quat"][rows]
        group_stamp = np.full(n_groups, np.iinfo(np.int64).max)
        np.minimum.at(group_stamp, group, stamp[rows])
        if complete.any():
            frames[int(u)] = _UserFrames(group_stamp[complete], positions[complete], quaternions[complete])
    report.users = {u: len(f.stamps) for u, f in frames.items()}
    return frames


def _follow_users(
    path: Path,
    frames: dict[int, _UserFrames],
    wanted: int | None,
    profile: RosbagProfile,
    report: ConversionReport,
    start_ns: int,
) -> list[int]:
    """The user ids to follow, in order: a chain of ids the same person had after tracker losses."""
    timing = profile.timing
    torso = JOINT_INDEX["TORSO"]
    successor: dict[int, int] = {}
    taken: set[int] = set()
    for u in sorted(frames, key=lambda u: (frames[u].stamps[-1], u)):
        end, last_torso = frames[u].stamps[-1], frames[u].positions[-1, torso]
        candidates = [
            v
            for v in frames
            if v != u
            and v not in taken
            and 0 < frames[v].stamps[0] - end <= timing.reacquire_s * 1e9
            and np.linalg.norm(frames[v].positions[0, torso] - last_torso) <= timing.reacquire_distance_m
        ]
        if candidates:
            v = min(candidates, key=lambda v: (frames[v].stamps[0], v))
            successor[u] = v
            taken.add(v)
    chains = []
    for u in sorted(u for u in frames if u not in taken):
        chain = [u]
        while chain[-1] in successor:
            chain.append(successor[chain[-1]])
        chains.append(chain)
    if wanted is not None:
        report.chosen_by = "--user"
        matching = [c for c in chains if wanted in c]
        if not matching:
            raise InputError(
                path,
                "/tf",
                f"no complete skeleton frames of user {wanted}",
                f"one of the users found: {', '.join(map(str, sorted(frames)))}",
            )
        chain = matching[0][matching[0].index(wanted) :]
    else:
        chain = max(chains, key=lambda c: (sum(len(frames[u].stamps) for u in c), -c[0]))
    for old, new in zip(chain, chain[1:]):
        report.user_changes.append((old, new, (frames[new].stamps[0] - start_ns) / 1e9))
    report.followed = tuple(chain)
    return chain


def _fill_gaps(
    path: Path, stamps: np.ndarray, period_ns: float, profile: RosbagProfile, report: ConversionReport
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(output stamps, source frame index per output frame or -1, tracked) with gaps filled."""
    step = np.diff(stamps)
    longest = int(step.max(initial=0))
    if longest > profile.timing.max_gap_s * 1e9:
        at = int(np.argmax(step))
        raise InputError(
            path,
            "/tf",
            f"the skeleton is missing for {longest / 1e9:.1f} s after frame stamp {stamps[at]}",
            f"gaps under timing.max_gap_s = {profile.timing.max_gap_s} s",
        )
    missing = np.where(step > profile.timing.gap_factor * period_ns, np.rint(step / period_ns).astype(np.int64) - 1, 0)
    missing = np.maximum(missing, 0)
    repeats = np.concatenate([missing + 1, [1]])
    source = np.repeat(np.arange(len(stamps)), repeats)
    first_out = np.cumsum(repeats) - repeats
    k = np.arange(len(source)) - first_out[source]
    out_stamps = stamps[source] + np.rint(k * period_ns).astype(np.int64)
    tracked = k == 0
    gap_at = np.flatnonzero(missing)
    report.gaps = [(int(first_out[i] + 2), int(missing[i])) for i in gap_at]
    return out_stamps, np.where(tracked, source, -1), tracked


# ---------------------------------------------------------------------------------------------
# Objects


def _object_type(raw: Any, class_map: dict[str, str]) -> str | None:
    if isinstance(raw, int | np.integer):
        return OBJECT_TYPES[raw] if 0 <= raw < len(OBJECT_TYPES) else None
    name = class_map.get(raw, raw)
    return name if name in OBJECT_TYPES else None


def _assemble_objects(
    rows: dict[str, list],
    stamps: np.ndarray,
    period_ns: float,
    threshold_ns: int,
    class_map: dict[str, str],
    report: ConversionReport,
    source_name: str,
) -> tuple[tuple[int, ...], tuple[str, ...], dict[str, np.ndarray]]:
    """Object ids, types and per-frame arrays from detections or object tf frames."""
    n = len(stamps)
    if not rows["stamp"]:
        return (), (), empty_object_arrays(n, 0)
    stamp, _, _ = correct_clock_jumps(
        np.asarray(rows["stamp"], np.int64), np.asarray(rows["log"], np.int64), threshold_ns
    )
    types = [_object_type(t, class_map) for t in rows["type"]]
    known = np.array([t is not None for t in types])
    report.detections += len(types)
    report.ignore(f"{source_name} of a class outside the CAD-120 object types", int((~known).sum()))
    keys = [str(k) if k != "" else f"class {t}" for k, t in zip(rows["key"], types)]
    if any(k.startswith("class ") for k, ok in zip(keys, known) if ok):
        report.notes.append(f"{source_name} without a tracking id are told apart by class only")
    valid_keys = sorted(
        {k for k, ok in zip(keys, known) if ok}, key=lambda k: (not k.isdigit(), int(k) if k.isdigit() else 0, k)
    )
    numeric = all(k.isdigit() for k in valid_keys)
    ids = tuple(int(k) for k in valid_keys) if numeric else tuple(range(1, len(valid_keys) + 1))
    if not numeric and valid_keys:
        report.notes.append(
            f"object tracking ids are not numbers: numbered 1..{len(ids)} in order {', '.join(valid_keys)}"
        )
    slot = {k: i for i, k in enumerate(valid_keys)}
    object_types: list[str] = [""] * len(valid_keys)
    for k, t in zip(keys, types):
        if t is not None and not object_types[slot[k]]:  # t is None where not known
            object_types[slot[k]] = t
    arrays = empty_object_arrays(n, len(ids))
    arrays["object_flags"][:] = FLAG_LOST
    row_index = np.flatnonzero(known)
    if len(row_index):
        k_index = np.array([slot[keys[i]] for i in row_index])
        s = stamp[row_index]
        right = np.minimum(np.searchsorted(stamps, s), n - 1)
        left = np.maximum(right - 1, 0)
        frame = np.where(np.abs(stamps[left] - s) <= np.abs(stamps[right] - s), left, right)
        inside = np.abs(stamps[frame] - s) <= period_ns / 2
        report.ignore(f"{source_name} between frames", int((~inside).sum()))
        row_index, k_index, frame = row_index[inside], k_index[inside], frame[inside]
        order = np.lexsort((row_index, k_index, frame))
        repeat = np.zeros(len(order), dtype=bool)
        repeat[1:] = (np.diff(frame[order]) == 0) & (np.diff(k_index[order]) == 0)
        report.ignore(f"{source_name} repeated in a frame", int(repeat.sum()))
        keep = order[~repeat]
        pos = np.asarray(rows["pos"], dtype=np.float64)
        arrays["object_centroids"][frame[keep], k_index[keep]] = pos[row_index[keep]]
        flags = FLAG_CENTROID
        if "size" in rows:
            arrays["object_extents"][frame[keep], k_index[keep]] = np.asarray(rows["size"], dtype=np.float64)[
                row_index[keep]
            ]
            flags |= FLAG_EXTENT
        arrays["object_flags"][frame[keep], k_index[keep]] = flags
    report.objects = len(ids)
    return ids, tuple(object_types), arrays


def _align_labels(
    labels: Labeling, labels_stamp: int, first_stamp: int, period_ns: float, n: int, report: ConversionReport
) -> Labeling:
    """Labels renumbered to the session's frames: label frame 1 is at the labels' header stamp,
    session frame 1 at the first complete skeleton frame, both at the nominal period."""
    shift = int(np.rint((first_stamp - labels_stamp) / period_ns))
    segments = tuple(
        replace(s, start_frame=max(s.start_frame - shift, 1), end_frame=min(s.end_frame - shift, n))
        for s in labels.segments
        if s.end_frame - shift >= 1 and s.start_frame - shift <= n
    )
    if shift or segments != labels.segments:
        report.notes.append(
            f"ground-truth segments renumbered by {-shift:+d} frames to the skeleton's frames and cut to 1..{n}"
        )
    return replace(labels, segments=segments)


# ---------------------------------------------------------------------------------------------
# The session


def _read_rows_recovering(path: Path, profile: RosbagProfile, report: ConversionReport, strict: bool) -> _Rows:
    """_read_rows of the log, or of its repaired copy when it is damaged (stages.salvage);
    with strict, a damaged log is refused instead."""
    with tempfile.TemporaryDirectory(prefix="atcrf-salvage-") as work:
        salvaged = salvage_log(path, Path(work))
        read_path = path
        if salvaged is not None:
            read_path, report.recovery = salvaged
            if strict:
                raise DamagedInput(path, report.recovery.damage)
        reader = _open_reader(read_path)
        try:
            return _read_rows(path, reader, profile, report)
        finally:
            reader.close()


def read_rosbag(
    path: Path,
    profile: RosbagProfile | None = None,
    user: int | None = None,
    rate_hz: float | None = None,
    strict: bool = False,
) -> tuple[Session, ConversionReport]:
    """Read a robot log into a Session and say what was found and done (InputError to refuse).
    A damaged log is read as far as valid (report.recovery says what was lost), or refused
    with DamagedInput when strict."""
    path = Path(path)
    profile = profile or RosbagProfile()
    files = bag_files(path)
    report = ConversionReport(path=path)
    rows = _read_rows_recovering(path, profile, report, strict)
    recovery = report.recovery
    timing = profile.timing
    threshold_ns = int(timing.clock_jump_s * 1e9)
    sk = {k: np.asarray(v, dtype=np.float64 if k in ("pos", "quat") else np.int64) for k, v in rows.skeleton.items()}
    report.skeleton_transforms = len(sk["stamp"])
    sk["stamp"], jumps, report.recorder_clock_jumps = correct_clock_jumps(sk["stamp"], sk["log"], threshold_ns)
    start_ns = int(sk["stamp"].min())
    report.clock_jumps = [(float((at - int(sk["log"].min())) / 1e9), size / 1e9) for at, size in jumps]
    by_user = _frames_by_user(sk, int(timing.stamp_tolerance_s * 1e9), report)
    if not by_user:
        raise InputError(
            path, "/tf", "no complete skeleton frame (all 15 joints at one stamp)", _skeleton_expectation(profile)
        )
    chain = _follow_users(path, by_user, user, profile, report, start_ns)
    stamps = np.concatenate([by_user[u].stamps for u in chain])
    positions = np.concatenate([by_user[u].positions for u in chain])
    quaternions = np.concatenate([by_user[u].quaternions for u in chain])
    if rate_hz is not None:
        period_ns = 1e9 / rate_hz
        report.rate_from = "--rate"
    else:
        steps = np.concatenate([np.diff(by_user[u].stamps) for u in chain])
        if not len(steps):
            raise InputError(path, "/tf", "one skeleton frame only: no frame rate", "at least two frames, or --rate")
        period_ns = float(np.median(steps))
    report.rate_hz = 1e9 / period_ns
    out_stamps, source, tracked = _fill_gaps(path, stamps, period_ns, profile, report)
    n = len(out_stamps)
    report.frames = n
    joint_positions = np.full((n, N_JOINTS, 3), np.nan)
    joint_positions[tracked] = positions[source[tracked]]
    orientations = np.full((n, N_ORIENTED_JOINTS, 9), np.nan)
    orientations[tracked] = quaternion_to_matrix(quaternions[source[tracked], :N_ORIENTED_JOINTS]).reshape(
        -1, N_ORIENTED_JOINTS, 9
    )
    confidence = tracked.astype(np.float64)
    if profile.objects.tf_frame:
        object_rows, what = rows.object_tf, "object tf frames"
    else:
        object_rows, what = rows.detections, "detections"
    ids, types, objects = _assemble_objects(
        object_rows, out_stamps, period_ns, threshold_ns, profile.objects.class_map, report, what
    )
    ground_truth = rows.ground_truth
    if ground_truth is not None:
        ground_truth = _align_labels(ground_truth, rows.ground_truth_stamp, out_stamps[0], period_ns, n, report)
        report.ground_truth = "simulated" if rows.simulated else "annotated"
        if tuple(ground_truth.object_ids) != ids:
            report.notes.append(
                f"ground-truth object ids {list(ground_truth.object_ids)} differ from the detected objects {list(ids)}"
            )
    info = SessionInfo(
        session_id=session_id_of(path),
        subject=profile.session.subject,
        activity=ground_truth.activity
        if ground_truth is not None and ground_truth.activity
        else profile.session.activity,
        object_ids=ids,
        object_types=types,
        source=SOURCE,
        source_digest=sha256_files(files),
        rate_hz=report.rate_hz,
        simulated=rows.simulated,
        has_depth=False,
        notes=(ORIENTATION_NOTE, *report.summary_lines()),
        recovered=recovery is not None,
        dropped_messages=recovery.dropped_messages if recovery is not None else None,
        lost_seconds=recovery.lost_seconds if recovery is not None else None,
        instructions=_instructions_on_one_clock(rows.instructions, jumps),
    )
    session = Session(
        info=info,
        frames=np.arange(1, n + 1, dtype=np.int64),
        stamps_ns=out_stamps,
        tracked=tracked,
        joint_positions=joint_positions,
        joint_confidence=np.repeat(confidence[:, None], N_JOINTS, axis=1),
        joint_orientations=orientations,
        orientation_confidence=np.repeat(confidence[:, None], N_ORIENTED_JOINTS, axis=1),
        ground_truth=ground_truth,
        extra={"report": report},
        **objects,
    )
    session.validate()
    return session, report


def _instructions_on_one_clock(
    given: list[tuple[int, int, Instruction]], jumps: list[tuple[int, int]]
) -> tuple[Instruction, ...]:
    """The instructions, their stamps moved back across the header clock jumps (bag time, size)
    recorded before them as the skeleton's were, in stamp order."""
    moved = [replace(i, stamp_ns=stamp - sum(size for at, size in jumps if at <= log_ns)) for stamp, log_ns, i in given]
    return in_stamp_order(moved)


def session_id_of(path: Path) -> str:
    """The session id of a log: the file stem, or the name of a bag directory."""
    path = Path(path)
    return path.name if path.is_dir() else path.stem


def session_output_path(path: Path, out_dir: Path) -> Path:
    return Path(out_dir) / f"{session_id_of(path)}.mcap"


def convert_rosbag(
    path: Path,
    out_dir: Path,
    profile: RosbagProfile | None = None,
    user: int | None = None,
    rate_hz: float | None = None,
    strict: bool = False,
) -> tuple[Path, Session, ConversionReport]:
    """Convert one robot log to out_dir/<stem>.mcap (atomic; nothing written when refused)."""
    path = Path(path)
    session, report = read_rosbag(path, profile, user, rate_hz, strict)
    out = session_output_path(path, out_dir)
    if out.resolve() == path.resolve() or path.resolve() in out.resolve().parents:
        raise InputError(out, None, "the output would overwrite the input log", "--out outside the log")
    write_session_mcap(out, session)
    return out, session, report
