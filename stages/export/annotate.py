"""The annotated MCAP: a session MCAP plus what atcrf found, and standard visual topics.

Besides every topic of the session MCAP (written by the same code, so byte-identical messages),
an annotated MCAP holds
- `/labels/detected` (atcrf_msgs/SegmentLabels): one message per (method, segmentation), at the
  first frame's stamp, in the order given;
- `/tf` (tf2_msgs/TFMessage): per frame, one transform per joint from frame `kinect` to child
  frame `skeleton_<joint>` (e.g. `skeleton_left_hand`). Orientation is the identity: CAD-120's
  joint orientation matrices are in OpenNI axes with an unsettled row/column convention
  (Skeleton.msg keeps them verbatim), so no rotation is derived from them. Joints whose position
  is unknown are left out; a frame without any known joint has no /tf message;
- `/markers` (visualization_msgs/MarkerArray): per frame the skeleton bones (LINE_LIST, ns
  `skeleton`), one CUBE per object (ns `objects`, id = object id) at its centroid, sized by its
  extent (DEFAULT_OBJECT_SIZE_M where unknown) and coloured by its current affordance
  (stages.export.palette; the first detected labeling, else the ground truth), and a
  TEXT_VIEW_FACING marker (ns `labels`) above the head with the current ground-truth and detected
  sub-activities. A marker whose thing is unknown in a frame is sent as DELETE, so nothing stale
  stays on screen;
- `/anticipation` (atcrf_msgs/Anticipation), only when anticipation tables are given: one
  message per (method, segmentation, fold, anticipation point, horizon), at the observed-until
  frame's stamp, right after that frame's messages (stages.export.anticipation_messages);
- `/instructions` (atcrf_msgs/Instruction) of a robot log, as in its session MCAP, and
  `/decisions` (atcrf_msgs/Decision), only when a decisions table is given: one message per
  (instruction, response policy), at the instruction's stamp, right after the last frame
  stamped at or before it (stages.export.decision_messages).
Foxglove and Rerun show these without configuration. Chunked, zstd, indexed, atomic.

The visual quantities are computed for all frames at once (`visual_arrays`); only the message
objects are built per frame.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from schemas import messages as m
from schemas.vocab import BONES, JOINTS
from stages.errors import InputError
from stages.export.anticipation_messages import anticipation_messages
from stages.export.decision_messages import decision_messages
from stages.export.frame_labels import FrameLabels, current_label_text, frame_labels, labeling_name, labeling_problem
from stages.export.palette import AFFORDANCE_RGBA, rgba_lookup
from stages.fileio import atomic_output
from stages.session import Labeling, Session
from stages.session_mcap import (
    McapSink,
    instruction_writer,
    labeling_from_message,
    labeling_message,
    session_metadata,
    session_start_ns,
    write_session_frames,
    write_session_header,
)

if TYPE_CHECKING:
    import pyarrow as pa

TOPIC_TF = "/tf"
TOPIC_MARKERS = "/markers"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"

JOINT_FRAMES: tuple[str, ...] = tuple(f"skeleton_{name.lower()}" for name in JOINTS)
BONE_WIDTH_M = 0.02
DEFAULT_OBJECT_SIZE_M = 0.12
TEXT_HEIGHT_M = 0.08
TEXT_ABOVE_HEAD_M = 0.35
TEXT_FALLBACK_POSITION = (2.0, 0.0, 2.0)  # where the label text goes in frames without a head
SKELETON_RGBA = (1.0, 1.0, 1.0, 1.0)
TEXT_RGBA = (1.0, 1.0, 1.0, 1.0)


@dataclass(frozen=True)
class VisualArrays:
    """Everything /tf and /markers show, for all N frames (K objects, B bones)."""

    joint_known: np.ndarray  # (N, 15) bool
    bone_known: np.ndarray  # (N, B) bool
    bone_points: np.ndarray  # (N, B, 2, 3) endpoints
    object_known: np.ndarray  # (N, K) bool: centroid known
    object_sizes: np.ndarray  # (N, K, 3)
    object_rgba: np.ndarray  # (N, K, 4) float 0..1
    text: np.ndarray  # (N,) str
    text_position: np.ndarray  # (N, 3)
    labels: list[FrameLabels]  # the ground truth (when known), then each detection
    affordance: np.ndarray  # (N, K) affordance index shown per object, -1 unknown


def check_detections(session: Session, detections: list[Labeling]) -> None:
    """ValueError when a detection does not fit the session or two share a (method, segmentation)."""
    names = [labeling_name(d) for d in detections]
    if len(set(names)) != len(names):
        raise ValueError(f"Session {session.info.session_id}: detections repeat a (method, segmentation): {names}")
    for d in detections:
        problem = labeling_problem(d, session)
        if problem:
            raise ValueError(f"Session {session.info.session_id}: {problem}")


def visual_arrays(session: Session, detections: list[Labeling]) -> VisualArrays:
    n, k = session.n_frames, session.n_objects
    pos = session.joint_positions
    joint_known = np.isfinite(pos).all(axis=2) & session.tracked[:, None]
    bones = np.array(BONES, dtype=np.int64)
    centroid_known = (session.object_flags & m.FLAG_CENTROID).astype(bool) & np.isfinite(session.object_centroids).all(
        axis=2
    )
    extent_known = (session.object_flags & m.FLAG_EXTENT).astype(bool)[..., None] & np.isfinite(session.object_extents)
    extent_known &= session.object_extents > 0

    truth = [frame_labels(session.ground_truth, session.frames, k)] if session.ground_truth is not None else []
    found = [frame_labels(d, session.frames, k) for d in detections]
    labels = truth + found
    shown = found[0] if found else truth[0] if truth else None  # objects show the first detection's affordances
    affordance = shown.affordances if shown is not None else np.full((n, k), -1)

    head = pos[:, JOINTS.index("HEAD")]
    text_position = np.where(joint_known[:, [0]], head + [0.0, 0.0, TEXT_ABOVE_HEAD_M], TEXT_FALLBACK_POSITION)
    text = current_label_text(labels, n)
    return VisualArrays(
        joint_known=joint_known,
        bone_known=joint_known[:, bones[:, 0]] & joint_known[:, bones[:, 1]],
        bone_points=pos[:, bones],
        object_known=centroid_known,
        object_sizes=np.where(extent_known, session.object_extents, DEFAULT_OBJECT_SIZE_M),
        object_rgba=rgba_lookup(AFFORDANCE_RGBA, affordance).astype(np.float64) / 255.0,
        text=text,
        text_position=text_position,
        labels=labels,
        affordance=affordance,
    )


class VisualMessages:
    """Builds the /tf and /markers message of one frame from VisualArrays.

    The constant parts of a Marker (identity orientation, empty texture and mesh) are built once
    and shared between messages: serialization only reads them.
    """

    def __init__(self, session: Session, arrays: VisualArrays):
        self.session = session
        self.a = arrays
        t = m.msg_class
        self.Point, self.Vector3, self.Pose = (
            t("geometry_msgs/msg/Point"),
            t("geometry_msgs/msg/Vector3"),
            t("geometry_msgs/msg/Pose"),
        )
        self.Color, self.Marker = t("std_msgs/msg/ColorRGBA"), t("visualization_msgs/msg/Marker")
        self.TransformStamped, self.Transform = (
            t("geometry_msgs/msg/TransformStamped"),
            t("geometry_msgs/msg/Transform"),
        )
        self.TFMessage, self.MarkerArray = t(TF_MESSAGE), t(MARKER_ARRAY)
        self.identity = t("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=0.0, w=1.0)
        self.forever = t("builtin_interfaces/msg/Duration")(sec=0, nanosec=0)
        empty = np.zeros(0, dtype=np.uint8)
        self.no_texture = t("sensor_msgs/msg/CompressedImage")(header=m.header(0, ""), format="", data=empty)
        self.no_mesh = t("visualization_msgs/msg/MeshFile")(filename="", data=empty)
        self.skeleton_color = self.Color(*SKELETON_RGBA)
        self.text_color = self.Color(*TEXT_RGBA)
        self.bone_scale = self.Vector3(x=BONE_WIDTH_M, y=0.0, z=0.0)
        self.text_scale = self.Vector3(x=0.0, y=0.0, z=TEXT_HEIGHT_M)
        self.object_ids = [int(x) for x in session.info.object_ids]

    def tf(self, i: int, hdr) -> object | None:
        known = np.flatnonzero(self.a.joint_known[i])
        if not len(known):
            return None
        pos = self.session.joint_positions[i]
        return self.TFMessage(
            transforms=[
                self.TransformStamped(
                    header=hdr,
                    child_frame_id=JOINT_FRAMES[j],
                    transform=self.Transform(translation=self.Vector3(*pos[j].tolist()), rotation=self.identity),
                )
                for j in known
            ]
        )

    def marker(
        self,
        hdr,
        ns: str,
        ident: int,
        kind: int,
        *,
        pose=None,
        scale=None,
        color=None,
        points=(),
        text: str = "",
        delete: bool = False,
    ):
        return self.Marker(
            header=hdr,
            ns=ns,
            id=ident,
            type=kind,
            action=self.Marker.DELETE if delete else self.Marker.ADD,
            pose=pose or self.Pose(position=self.Point(x=0.0, y=0.0, z=0.0), orientation=self.identity),
            scale=scale or self.Vector3(x=1.0, y=1.0, z=1.0),
            color=color or self.skeleton_color,
            lifetime=self.forever,
            frame_locked=False,
            points=list(points),
            colors=[],
            texture_resource="",
            texture=self.no_texture,
            uv_coordinates=[],
            text=text,
            mesh_resource="",
            mesh_file=self.no_mesh,
            mesh_use_embedded_materials=False,
        )

    def point_pose(self, xyz: np.ndarray):
        return self.Pose(position=self.Point(*xyz.tolist()), orientation=self.identity)

    def markers(self, i: int, hdr) -> object:
        a, M = self.a, self.Marker
        bones = a.bone_points[i][a.bone_known[i]].reshape(-1, 3).tolist()
        out = [
            self.marker(
                hdr,
                "skeleton",
                0,
                M.LINE_LIST,
                scale=self.bone_scale,
                points=[self.Point(*p) for p in bones],
                delete=not bones,
            )
        ]
        for o, ident in enumerate(self.object_ids):
            if a.object_known[i, o]:
                out.append(
                    self.marker(
                        hdr,
                        "objects",
                        ident,
                        M.CUBE,
                        pose=self.point_pose(self.session.object_centroids[i, o]),
                        scale=self.Vector3(*a.object_sizes[i, o].tolist()),
                        color=self.Color(*a.object_rgba[i, o].tolist()),
                    )
                )
            else:
                out.append(self.marker(hdr, "objects", ident, M.CUBE, delete=True))
        out.append(
            self.marker(
                hdr,
                "labels",
                0,
                M.TEXT_VIEW_FACING,
                pose=self.point_pose(a.text_position[i]),
                scale=self.text_scale,
                color=self.text_color,
                text=str(a.text[i]),
            )
        )
        return self.MarkerArray(markers=out)


def session_anticipation_messages(
    session: Session,
    anticipations: pa.Table,
    object_anticipations: pa.Table,
    trajectories: pa.Table | None = None,
) -> list[tuple[int, Any]]:
    """The /anticipation messages of the tables' rows of `session` (at its own rate: the
    positions the tables count are its frames), with the anticipated_trajectories rows when given."""
    import pyarrow.compute as pc

    sid = session.info.session_id

    def own(table: pa.Table) -> pa.Table:
        return table.filter(pc.equal(table["session_id"], sid))

    return anticipation_messages(
        own(anticipations),
        own(object_anticipations),
        session.stamps_ns,
        session.info.object_ids,
        rate_hz=session.info.rate_hz,
        trajectories=None if trajectories is None else own(trajectories),
    )


def write_annotated_mcap(
    out: Path,
    session: Session,
    detections: list[Labeling],
    anticipations: tuple[pa.Table, ...] | None = None,
    decisions: pa.Table | None = None,
) -> dict[str, int]:
    """Write the annotated MCAP of `session` with `detections` at `out`, atomically.

    `anticipations`, when given, are the (anticipations, object_anticipations) tables, and
    optionally anticipated_trajectories,
    (schemas.anticipation_tables; rows of other sessions are left out) to write as
    `/anticipation`; without them the file is what it was before anticipation existed.
    `decisions`, when given, is the respond step's table (schemas.response_tables) to write as
    `/decisions`; a session without instructions and decisions gets the file it got before they
    existed. Returns the number of messages written per topic.
    """
    session.validate()
    check_detections(session, detections)
    anticipated = session_anticipation_messages(session, *anticipations) if anticipations is not None else []
    visuals = VisualMessages(session, visual_arrays(session, detections))
    start = session_start_ns(session)
    decided = decision_messages(session, decisions) if decisions is not None else []
    counts = {
        TOPIC_TF: 0,
        TOPIC_MARKERS: 0,
        m.TOPIC_ANTICIPATION: len(anticipated),
        m.TOPIC_INSTRUCTIONS: len(session.instructions),
        m.TOPIC_DECISIONS: len(decided),
    }
    pending = iter(anticipated)
    next_anticipation = next(pending, None)
    pending_decisions = iter(decided)
    next_decision = next(pending_decisions, None)
    with atomic_output(Path(out)) as tmp, open(tmp, "wb") as stream:
        sink = McapSink(stream)
        write_instructions = instruction_writer(sink, session)
        write_session_header(sink, session)
        for labeling in detections:
            sink.write(m.TOPIC_DETECTED, m.SEGMENT_LABELS, start, labeling_message(labeling, start))

        def write_visuals(i: int) -> None:
            stamp = int(session.stamps_ns[i])
            hdr = m.header(stamp)
            tf = visuals.tf(i, hdr)
            if tf is not None:
                sink.write(TOPIC_TF, TF_MESSAGE, stamp, tf)
                counts[TOPIC_TF] += 1
            sink.write(TOPIC_MARKERS, MARKER_ARRAY, stamp, visuals.markers(i, hdr))
            counts[TOPIC_MARKERS] += 1
            nonlocal next_anticipation, next_decision
            while next_anticipation is not None and next_anticipation[1].observed_until_position == i:
                sink.write(m.TOPIC_ANTICIPATION, m.ANTICIPATION, *next_anticipation)
                next_anticipation = next(pending, None)
            if write_instructions is not None:
                write_instructions(i)
            while next_decision is not None and next_decision[0] == i:
                sink.write(m.TOPIC_DECISIONS, m.DECISION, *next_decision[1:])
                next_decision = next(pending_decisions, None)

        write_session_frames(sink, session, after_frame=write_visuals)
        metadata = session_metadata(session)
        metadata["detected_labelings"] = json.dumps([labeling_name(d) for d in detections])
        if anticipations is not None:
            names = dict.fromkeys(f"{msg.method}/{msg.segmentation}" for _, msg in anticipated)
            metadata["anticipations"] = json.dumps(list(names))
        sink.finish(metadata)
    counts.update(
        {
            m.TOPIC_SESSION: 1,
            m.TOPIC_GROUND_TRUTH: int(session.ground_truth is not None),
            m.TOPIC_DETECTED: len(detections),
            m.TOPIC_SKELETON: session.n_frames,
            m.TOPIC_OBJECTS: session.n_frames if session.n_objects else 0,
        }
    )
    return {topic: c for topic, c in counts.items() if c}


def read_topic(path: Path, topic: str, typename: str) -> list[Any]:
    """The decoded messages of `topic` in an MCAP, in file order; [] when it has none. InputError
    when the file is no MCAP or a message is not a `typename`."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    path = Path(path)
    out: list[Any] = []
    try:
        with open(path, "rb") as stream:
            for index, (schema, _, message) in enumerate(make_reader(stream).iter_messages(topics=[topic])):
                found = schema.name if schema else ""
                if found != typename:
                    raise InputError(path, f"message {index} on {topic}", f"type {found!r}", typename)
                try:
                    out.append(m.deserialize(message.data, typename))
                except Exception as exc:  # rosbags raises several types for bad CDR
                    raise InputError(path, f"message {index} on {topic}", f"cannot decode {typename}: {exc}") from None
    except (McapError, OSError, ValueError, KeyError, EOFError, struct.error) as exc:
        raise InputError(path, None, f"not a readable MCAP file: {exc}") from None
    return out


def read_detected_labelings(path: Path) -> list[Labeling]:
    """The `/labels/detected` labelings of an (annotated) MCAP, in file order; [] when it has none."""
    return [labeling_from_message(msg) for msg in read_topic(path, m.TOPIC_DETECTED, m.SEGMENT_LABELS)]


def read_anticipations(path: Path) -> list[Any]:
    """The `/anticipation` messages (atcrf_msgs/Anticipation) of an annotated MCAP, in file order."""
    return read_topic(path, m.TOPIC_ANTICIPATION, m.ANTICIPATION)


def read_decisions(path: Path) -> list[Any]:
    """The `/decisions` messages (atcrf_msgs/Decision) of an annotated MCAP, in file order."""
    return read_topic(path, m.TOPIC_DECISIONS, m.DECISION)
