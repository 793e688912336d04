"""The Rerun recording of a session: what the person and the objects did, and what was detected.

Entities (all per-frame data sent as columns, one row per frame, on two timelines: `frame`, the
source's 1-based frame number, and `time`, the stamp as a duration from zero, or as a timestamp
when the stamps are wall-clock times of a robot log):
- `world` (static FLU view coordinates: x forward, y left, z up, as the canonical frame);
- `world/skeleton`: rr.Points3D keypoints (class 0 "person", keypoint id = joint index) under an
  annotation context naming the 15 joints with schemas.vocab.BONES as keypoint connections; an
  untracked frame has an empty row, unknown joints are left out;
- `world/objects`: rr.Boxes3D where the centroid is known, labelled `<type> <id>: <affordance>`
  and coloured by the current affordance (first detected labeling, else the ground truth, as
  in the annotated MCAP; stages.export.palette);
- `world/camera`: the Kinect at the origin as an rr.Pinhole with CAD-120's intrinsics
  (stages.geometry; Objects.msg boxes are in that 640 x 480 image), looking along +x; under it
  `world/camera/depth`, the depth image (when a depth source is given; the 3D view also shows
  it back-projected, beside the skeleton), and `world/camera/boxes`, the valid 2D boxes
  (rr.Boxes2D, same labels and colours);
- `labels/ground_truth`, `labels/detected/<method>/<segmentation>`: one rr.StateChange (the
  timeline strip, with a static rr.StateConfiguration colouring the 10 sub-activities) and one
  rr.TextLog per segment, at its first frame;
- `labels/anticipated/<method>/<segmentation>/<horizon>s/top<r>` (from /anticipation messages,
  one method and horizon as chosen by `choose_anticipations`): at each anticipation point, one
  rr.StateChange per rank r = 1, 2, 3: the sub-activity the r-th best hypothesis anticipates for
  the horizon's end (`-` where it has no r-th), beside the detected strips; and on
  `labels/anticipated/<method>/<segmentation>/<horizon>s` an rr.TextLog per point with each
  hypothesis' weight and its sub-activities with their durations;
- `world/anticipated/<method>/<segmentation>/<horizon>s` (the same messages): at each
  anticipation point, rr.LineStrips3D of the hypotheses' anticipated trajectories of the moved
  object or hand, brighter for the heavier (grey level in proportion to the weight over the
  point's heaviest), and under `.../targets` rr.Points3D of their sampled targets; a point
  without a moving hypothesis clears them;
- `labels/decisions/<policy>` (from /decisions messages of an annotated robot log): per
  instruction, an rr.StateChange (the decision: pour, wait, open, keep_closed) and an rr.TextLog
  (the decision, whether the ground truth agrees, and the top-3 anticipations it rested on),
  at the instruction's own stamp (`frame`: the last frame stamped at or before it);
- `labels/current`: rr.TextDocument per frame with the current sub-activity of every labeling;
- `notes`: rr.TextLog of layers left out (no depth, no detections), also logged with `logging`.
A default blueprint lays out the 3D view, the image, the labels and the state timeline.

rerun is imported inside the functions (the command line must start without it). The recording
id is derived from the session id, so replays of a session are one recording in the viewer. The
content is deterministic, the .rrd bytes are not: rerun stamps every chunk and row with its own
time-based ids.
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Callable, Sequence
from itertools import groupby
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from schemas import messages as m
from schemas.vocab import AFFORDANCES, BONES, JOINTS, SUB_ACTIVITIES
from stages.errors import UsageError
from stages.export.annotate import check_detections, visual_arrays
from stages.export.anticipation_messages import NO_MOVED_OBJECT
from stages.export.frame_labels import NO_LABEL, current_label_text
from stages.export.palette import AFFORDANCE_RGBA, SUB_ACTIVITY_RGBA, packed_rgba, rgba_lookup
from stages.fileio import atomic_output
from stages.geometry import CX, CY, FX, FY, IMAGE_HEIGHT, IMAGE_WIDTH
from stages.ingest.cad120 import DEFAULT_DEPTH_SCALE
from stages.session import Labeling, SegmentLabel, Session

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

log = logging.getLogger(__name__)

APPLICATION_ID = "atcrf"
WALL_CLOCK_AFTER_NS = 946_684_800 * 1_000_000_000  # stamps after 2000-01-01 are wall-clock times
JOINT_RADIUS_M = 0.03
CAMERA = "world/camera"
# The camera's axes (right, down, forward) in the canonical frame (x forward, y left, z up), as columns.
CAMERA_RDF_IN_WORLD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
DEFAULT_HORIZON_S = 3.0  # Table 2's horizon: the one a replay shows unless told

DepthFrames = Callable[[int], "np.ndarray | bytes | None"]
"""Source frame number -> the depth image of that frame: a 16-bit array (480 x 640) or the bytes
of a 16-bit PNG (logged without decoding); None when that frame has none."""


def recording_id(session_id: str) -> str:
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"atcrf/session/{session_id}"))


def cad120_depth_frames(folder: Path) -> DepthFrames | None:
    """Depth frames from a CAD-120 image folder (`Depth_<f>.png`, passed on still encoded), or
    None when the folder holds none."""
    folder = Path(folder)
    if not any(folder.glob("Depth_*.png")):
        return None

    def read(frame: int) -> bytes | None:
        path = folder / f"Depth_{frame}.png"
        return path.read_bytes() if path.is_file() else None

    return read


def detected_entity(labeling: Labeling) -> str:
    return f"labels/detected/{labeling.method}/{labeling.segmentation}"


def anticipated_entity(method: str, segmentation: str, horizon_s: float) -> str:
    return f"labels/anticipated/{method}/{segmentation}/{horizon_s:g}s"


def choose_anticipations(
    messages: Sequence[Any], method: str | None = None, horizon_s: float | None = None
) -> list[Any]:
    """The /anticipation messages of one (method, segmentation) and horizon, for a replay.

    `method` is `M` or `M/SEGMENTATION` (default: the first message's method and segmentation;
    M alone: its first segmentation in the messages); `horizon_s` defaults to DEFAULT_HORIZON_S
    when present, else the shortest. UsageError naming what there is when the choice is absent."""
    if not messages:
        if method is not None or horizon_s is not None:
            raise UsageError("the recording has no /anticipation messages to choose a method or horizon from")
        return []
    names = list(dict.fromkeys(f"{msg.method}/{msg.segmentation}" for msg in messages))
    wanted = names[0] if method is None else method
    name = next((n for n in names if wanted in (n, n.split("/")[0])), None)
    if name is None:
        raise UsageError(f"no anticipations of {wanted!r}: the recording has {', '.join(names)}")
    of_method = [msg for msg in messages if f"{msg.method}/{msg.segmentation}" == name]
    horizons = sorted({float(msg.horizon_s) for msg in of_method})
    horizon = (
        horizon_s if horizon_s is not None else DEFAULT_HORIZON_S if DEFAULT_HORIZON_S in horizons else horizons[0]
    )
    if horizon not in horizons:
        raise UsageError(
            f"no anticipations of {name} at {horizon:g} s: it has {', '.join(f'{h:g} s' for h in horizons)}"
        )
    return [msg for msg in of_method if float(msg.horizon_s) == horizon]


def default_blueprint() -> rrb.Blueprint:
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial3DView(origin="world", name="Person and objects"),
                rrb.Spatial2DView(origin=CAMERA, name="Depth and boxes"),
                column_shares=[3, 2],
            ),
            rrb.Horizontal(
                rrb.TextDocumentView(origin="labels/current", name="Current sub-activity"),
                rrb.TextLogView(origin="/", contents=["+ /labels/**", "+ /notes"], name="Segments and notes"),
                column_shares=[1, 2],
            ),
            rrb.StateTimelineView(origin="labels", name="Sub-activity timeline"),
            row_shares=[4, 2, 2],
        ),
        rrb.TimePanel(state="expanded"),
        collapse_panels=False,
    )


class _Replay:
    """Logs one session into a RecordingStream; each method is one layer."""

    def __init__(self, rec: rr.RecordingStream, session: Session, detections: list[Labeling]):
        import rerun as rr

        self.rr, self.rec, self.s = rr, rec, session
        self.visuals = visual_arrays(session, detections)
        self.notes: list[str] = []
        stamps = session.stamps_ns.astype(np.int64)
        self.wall_clock = bool(session.n_frames and stamps[0] >= WALL_CLOCK_AFTER_NS)
        self.frame_index = {int(f): i for i, f in enumerate(session.frames)}

    def indexes(self, rows: np.ndarray, stamps: np.ndarray | None = None) -> list:
        """The two timelines at frame positions `rows`, on `time` at their frames' stamps or at
        the `stamps` given (an event between two frames)."""
        stamps = (self.s.stamps_ns[rows] if stamps is None else stamps).astype(np.int64)
        time = (
            self.rr.TimeColumn("time", timestamp=stamps.astype("datetime64[ns]"))
            if self.wall_clock
            else self.rr.TimeColumn("time", duration=stamps.astype("timedelta64[ns]"))
        )
        return [self.rr.TimeColumn("frame", sequence=self.s.frames[rows].astype(np.int64)), time]

    def at_position(self, i: int) -> None:
        """Set both timelines to frame position `i` (for rec.log; send_columns takes `indexes`)."""
        self.rec.set_time("frame", sequence=int(self.s.frames[i]))
        stamp = int(self.s.stamps_ns[i])
        if self.wall_clock:
            self.rec.set_time("time", timestamp=np.datetime64(stamp, "ns"))
        else:
            self.rec.set_time("time", duration=np.timedelta64(stamp, "ns"))

    def note(self, text: str) -> None:
        log.info("%s: %s", self.s.info.session_id, text)
        self.notes.append(text)

    def world(self) -> None:
        rr = self.rr
        self.rec.log("world", rr.ViewCoordinates.FLU, static=True)
        context = rr.AnnotationContext(
            [
                rr.ClassDescription(
                    info=rr.AnnotationInfo(id=0, label="person"),
                    keypoint_annotations=[rr.AnnotationInfo(id=j, label=name) for j, name in enumerate(JOINTS)],
                    keypoint_connections=list(BONES),
                )
            ]
        )
        self.rec.log("world/skeleton", context, static=True)
        self.rec.log(
            CAMERA,
            rr.Transform3D(mat3x3=CAMERA_RDF_IN_WORLD),
            rr.Pinhole(
                focal_length=[FX, FY],
                principal_point=[CX, CY],
                resolution=[IMAGE_WIDTH, IMAGE_HEIGHT],
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=0.5,
            ),
            static=True,
        )

    def skeleton(self) -> None:
        known = self.visuals.joint_known
        frame_of, joint_of = np.nonzero(known)
        self.rec.send_columns(
            "world/skeleton",
            indexes=self.indexes(np.arange(self.s.n_frames)),
            columns=self.rr.Points3D.columns(
                positions=self.s.joint_positions[frame_of, joint_of],
                radii=np.full(len(joint_of), JOINT_RADIUS_M, np.float32),
                class_ids=np.zeros(len(joint_of), np.uint16),
                keypoint_ids=joint_of.astype(np.uint16),
            ).partition(known.sum(axis=1)),
        )

    def object_labels(self, affordance_names: np.ndarray) -> np.ndarray:
        """(N, K) `<type> <id>: <affordance>`."""
        heads = np.array([f"{t} {i}: " for t, i in zip(self.s.info.object_types, self.s.info.object_ids)], dtype=object)
        return heads[None, :] + affordance_names

    def objects(self) -> None:
        s, n, k = self.s, self.s.n_frames, self.s.n_objects
        if not k:
            self.note("the session has no objects: object layers absent")
            return
        affordance = self.visuals.affordance
        names = np.array([*AFFORDANCES, "unlabelled"], dtype=object)[affordance]
        labels = self.object_labels(names)
        colours = rgba_lookup(AFFORDANCE_RGBA, affordance)
        rows = np.arange(n)

        known = self.visuals.object_known
        f3, o3 = np.nonzero(known)
        self.rec.send_columns(
            "world/objects",
            indexes=self.indexes(rows),
            columns=self.rr.Boxes3D.columns(
                centers=s.object_centroids[f3, o3],
                half_sizes=self.visuals.object_sizes[f3, o3] / 2.0,
                colors=colours[f3, o3],
                labels=labels[f3, o3].astype(str),
            ).partition(known.sum(axis=1)),
        )
        boxes = s.object_boxes
        valid = (s.object_flags & m.FLAG_BOX_VALID).astype(bool) & np.isfinite(boxes).all(axis=2)
        f2, o2 = np.nonzero(valid)
        b = boxes[f2, o2]
        self.rec.send_columns(
            f"{CAMERA}/boxes",
            indexes=self.indexes(rows),
            columns=self.rr.Boxes2D.columns(
                centers=(b[:, :2] + b[:, 2:]) / 2.0,
                half_sizes=np.abs(b[:, 2:] - b[:, :2]) / 2.0,
                colors=colours[f2, o2],
                labels=labels[f2, o2].astype(str),
            ).partition(valid.sum(axis=1)),
        )

    def depth(self, depth_frames: DepthFrames | None, depth_scale: float) -> None:
        """The depth images; `depth_scale` is millimetres per depth unit, as convert's setting."""
        if depth_frames is None:
            self.note("no depth source given: depth image layer absent")
            return
        meter = 1000.0 / depth_scale  # rerun: depth units per metre
        logged = 0
        for i, frame in enumerate(self.s.frames.tolist()):  # one image per frame, read lazily
            image = depth_frames(int(frame))
            if image is None:
                continue
            self.at_position(i)
            layer: rr.EncodedDepthImage | rr.DepthImage
            if isinstance(image, bytes):
                layer = self.rr.EncodedDepthImage(image, media_type="image/png", meter=meter)
            else:
                layer = self.rr.DepthImage(image, meter=meter)
            self.rec.log(f"{CAMERA}/depth", layer)
            logged += 1
        self.rec.reset_time()
        if not logged:
            self.note("the depth source has no image for any frame of the session: depth image layer absent")

    def segment_text(self, seg: SegmentLabel) -> str:
        text = f"frames {seg.start_frame}-{seg.end_frame}: {seg.sub_activity}"
        if seg.affordances:
            objects = zip(self.s.info.object_types, self.s.info.object_ids, seg.affordances)
            text += " (" + ", ".join(f"{t} {i}: {a}" for t, i, a in objects) + ")"
        if not np.isnan(seg.score):
            text += f" score {seg.score:.3g}"
        return text

    def state_configuration(self, entity: str) -> None:
        """The sub-activity colours of a state strip."""
        self.rec.log(
            entity,
            self.rr.StateConfiguration(values=list(SUB_ACTIVITIES), colors=packed_rgba(SUB_ACTIVITY_RGBA[:-1])),
            static=True,
        )

    def labeling(self, entity: str, labeling: Labeling) -> None:
        rr = self.rr
        self.state_configuration(entity)
        starts = [
            (self.frame_index[seg.start_frame], seg) for seg in labeling.segments if seg.start_frame in self.frame_index
        ]
        if not starts:
            self.note(f"{entity}: no segment starts at a frame of the session")
            return
        rows = np.array([i for i, _ in starts])
        text = [self.segment_text(seg) for _, seg in starts]
        self.rec.send_columns(
            entity,
            indexes=self.indexes(rows),
            columns=[
                *rr.StateChange.columns(state=[seg.sub_activity for _, seg in starts]),
                *rr.TextLog.columns(text=text),
            ],
        )

    def anticipation_text(self, msg: Any) -> str:
        rate = float(msg.rate_hz)
        frame = int(self.s.frames[msg.observed_until_position])
        lines = [f"observed until frame {frame}, {float(msg.horizon_s):g} s ahead:"]
        for r, hyp in enumerate(msg.hypotheses, start=1):
            frames = [
                (sub, sum(run.last_position - run.first_position + 1 for run in runs))
                for sub, runs in groupby(hyp.runs, key=lambda run: run.sub_activity)
            ]
            lines.append(f"{r}. ({hyp.weight:.2f}) " + ", ".join(f"{sub} {n / rate:.1f} s" for sub, n in frames))
        return "\n".join(lines)

    def anticipations(self, messages: Sequence[Any]) -> None:
        """The anticipation strips of each (method, segmentation, horizon) among `messages`."""
        groups: dict[tuple[str, str, float], list[Any]] = {}
        for msg in messages:
            groups.setdefault((msg.method, msg.segmentation, float(msg.horizon_s)), []).append(msg)
        for key, group in groups.items():
            entity = anticipated_entity(*key)
            shown = [msg for msg in group if msg.observed_until_position < self.s.n_frames]
            if len(shown) < len(group):
                self.note(f"{entity}: {len(group) - len(shown)} anticipations after the session's last frame left out")
            if not shown:
                continue
            rows = np.array([msg.observed_until_position for msg in shown], dtype=np.int64)
            for r in range(max(len(msg.hypotheses) for msg in shown)):
                self.state_configuration(f"{entity}/top{r + 1}")
                at_horizon = [
                    msg.hypotheses[r].runs[-1].sub_activity if r < len(msg.hypotheses) else NO_LABEL for msg in shown
                ]
                self.rec.send_columns(
                    f"{entity}/top{r + 1}",
                    indexes=self.indexes(rows),
                    columns=self.rr.StateChange.columns(state=at_horizon),
                )
            self.rec.send_columns(
                entity,
                indexes=self.indexes(rows),
                columns=self.rr.TextLog.columns(text=[self.anticipation_text(msg) for msg in shown]),
            )
            self.trajectories(f"world/anticipated/{entity.removeprefix('labels/anticipated/')}", shown)

    def trajectories(self, entity: str, messages: Sequence[Any]) -> None:
        """The anticipated trajectories and targets of each message at its observed frame."""
        rr = self.rr
        for msg in messages:
            moving = [h for h in msg.hypotheses if any(int(r.moved_object) != NO_MOVED_OBJECT for r in h.runs)]
            strips = [np.concatenate([r.moved_object_positions for r in h.runs]).reshape(-1, 3) for h in moving]
            heaviest = max((float(h.weight) for h in moving), default=1.0) or 1.0
            grey = [int(round(255 * float(h.weight) / heaviest)) for h in moving]
            targets = [np.asarray(h.target, dtype=np.float64) for h in moving if len(h.target) == 3]
            self.at_position(int(msg.observed_until_position))
            self.rec.log(entity, rr.LineStrips3D(strips, colors=[[g, g, g] for g in grey]))
            self.rec.log(f"{entity}/targets", rr.Points3D(np.reshape(targets, (-1, 3)), radii=0.02))
        self.rec.reset_time()

    def decisions(self, messages: Sequence[Any]) -> None:
        """The response decisions of each policy among `messages`, at their instructions' stamps."""
        groups: dict[str, list[Any]] = {}
        for msg in messages:
            groups.setdefault(msg.policy, []).append(msg)
        for policy, group in groups.items():
            entity = f"labels/decisions/{policy}"
            stamps = np.array([m.nanoseconds(msg.header.stamp) for msg in group], dtype=np.int64)
            rows = np.maximum(np.searchsorted(self.s.stamps_ns, stamps, side="right") - 1, 0)
            indexes = self.indexes(rows, stamps)
            self.rec.send_columns(
                entity, indexes=indexes, columns=self.rr.StateChange.columns(state=[msg.decision for msg in group])
            )
            self.rec.send_columns(
                entity, indexes=indexes, columns=self.rr.TextLog.columns(text=[decision_text(msg) for msg in group])
            )

    def current(self) -> None:
        text = current_label_text(self.visuals.labels, self.s.n_frames, separator="  \n").astype(str)
        self.rec.send_columns(
            "labels/current",
            indexes=self.indexes(np.arange(self.s.n_frames)),
            columns=self.rr.TextDocument.columns(text=text, media_type=np.full(len(text), "text/markdown")),
        )

    def write_notes(self) -> None:
        if self.notes and self.s.n_frames:
            rows = np.zeros(len(self.notes), dtype=np.int64)
            self.rec.send_columns(
                "notes",
                indexes=self.indexes(rows),
                columns=self.rr.TextLog.columns(text=self.notes, level=np.full(len(self.notes), "INFO")),
            )


def decision_text(msg: Any) -> str:
    """e.g. 'pour: wait (markov), correct: the object is used at position 95 (seen until position
    80)', then its top-3 anticipations, one a line."""
    verdict = "correct" if msg.correct else "wrong"
    truth = (
        f"the object is used at position {msg.first_use_position}"
        if msg.truth
        else f"the object is not used within {msg.window_s:g} s"
    )
    seen = f"seen until position {msg.observed_until_position}"
    head = f"{msg.kind}: {msg.decision} ({msg.policy}), {verdict}: {truth} ({seen})"
    return "\n".join([head, *(f"{r}. {text}" for r, text in enumerate(msg.anticipations, start=1))])


def log_session(
    rec: rr.RecordingStream,
    session: Session,
    detections: list[Labeling],
    depth_frames: DepthFrames | None = None,
    depth_scale: float = DEFAULT_DEPTH_SCALE,
    anticipations: Sequence[Any] = (),
    decisions: Sequence[Any] = (),
) -> list[str]:
    """Log every layer of `session` into `rec`; return the notes on layers left out.

    `depth_scale`: millimetres per unit of the depth images (CAD-120's is not settled; the
    convert step's `depth_scale` setting). `anticipations`: decoded /anticipation messages
    (stages.export.annotate.read_anticipations), usually one method's at one horizon
    (`choose_anticipations`). `decisions`: decoded /decisions messages
    (stages.export.annotate.read_decisions; a robot log's only)."""
    session.validate()
    check_detections(session, detections)
    replay = _Replay(rec, session, detections)
    replay.world()
    replay.skeleton()
    replay.objects()
    replay.depth(depth_frames, depth_scale)
    if session.ground_truth is not None:
        replay.labeling("labels/ground_truth", session.ground_truth)
    else:
        replay.note("the session has no ground truth: ground-truth label layer absent")
    for d in detections:
        replay.labeling(detected_entity(d), d)
    if not detections:
        replay.note("no detected labelings given: detected label layer absent")
    replay.anticipations(anticipations)
    if not anticipations:
        replay.note("no anticipations given: anticipated label layer absent")
    replay.decisions(decisions)
    replay.current()
    replay.write_notes()
    return replay.notes


def new_recording(session: Session) -> rr.RecordingStream:
    import rerun as rr

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(session.info.session_id), send_properties=False)
    rec.send_recording_name(session.info.session_id)
    return rec


def write_rrd(
    out: Path,
    session: Session,
    detections: list[Labeling],
    depth_frames: DepthFrames | None = None,
    depth_scale: float = DEFAULT_DEPTH_SCALE,
    anticipations: Sequence[Any] = (),
    decisions: Sequence[Any] = (),
) -> list[str]:
    """Write the Rerun recording of `session` to `out` (atomically); return the notes."""
    with atomic_output(Path(out)) as tmp:
        rec = new_recording(session)
        rec.save(tmp, default_blueprint=default_blueprint())
        try:
            notes = log_session(rec, session, detections, depth_frames, depth_scale, anticipations, decisions)
            rec.flush()
        finally:
            rec.disconnect()
    return notes


def spawn_replay(
    session: Session,
    detections: list[Labeling],
    depth_frames: DepthFrames | None = None,
    depth_scale: float = DEFAULT_DEPTH_SCALE,
    anticipations: Sequence[Any] = (),
    decisions: Sequence[Any] = (),
) -> list[str]:
    """Open a Rerun viewer and stream the recording of `session` into it; return the notes."""
    rec = new_recording(session)
    rec.spawn(default_blueprint=default_blueprint())
    notes = log_session(rec, session, detections, depth_frames, depth_scale, anticipations, decisions)
    rec.flush()
    return notes
