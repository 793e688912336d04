"""Write a robot log as a robot would record it: a ROS1 bag or a ROS 2 bag (MCAP storage).

Topics, as openni_tracker, a 3D object detector and a Kinect driver publish them:
- `/tf`: one transform per joint and tracked user per message, child `<joint>_<user>` under
  `openni_depth_frame` (ROS1, tf/tfMessage) or `camera_depth_frame` (ROS 2, tf2_msgs/TFMessage),
  the joints in openni_tracker's publishing order, each a few microseconds after the previous.
- `/objects`: vision_msgs/Detection3DArray, one detection per object (class = CAD-120 object type,
  tracking id = object id; see stages.ingest.ros_types for the two vision_msgs layouts).
- `/camera/depth/camera_info`: sensor_msgs/CameraInfo with CAD-120's intrinsics.
- `/atcrf/simulated_ground_truth`: atcrf_msgs/SegmentLabels, once, when labels are given. Its
  topic name says that these labels are simulated ground truth, not a human's annotation. Its
  header stamp is that of the recording's frame 1, which the segments' frame numbers count from.
- `/instructions`: atcrf_msgs/Instruction, one per instruction given (a scenario's "pour" and
  "door" decisions), stamped in the robot's clock like the sensors' headers.
`BagLayout` varies the rest: ROS 2 storage (MCAP or sqlite3), objects as tf frames, "/" prefixes.

Each message is recorded (bag time) a few milliseconds after its header stamp. `Untidiness`
injects what real recordings show; `write_robot_bag` returns what it injected, so that tests can
compare the reader's report with the truth. Deterministic for a seed.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal, TypeVar

import numpy as np

from schemas.messages import INSTRUCTION, TOPIC_INSTRUCTIONS
from schemas.vocab import JOINT_INDEX, N_JOINTS, OBJECT_TYPES
from stages.fileio import atomic_output
from stages.geometry import CX, CY, FX, FY, IMAGE_HEIGHT, IMAGE_WIDTH
from stages.ingest import ros_types
from stages.ingest.openni_tf import (
    OPENNI_JOINTS,
    PUBLISH_ORDER,
    ROS1_PARENT_FRAME,
    ROS2_PARENT_FRAME,
    joint_frame_name,
    matrix_to_quaternion,
)
from stages.ingest.rosbag_profile import SIMULATED_GROUND_TRUTH_TOPIC
from stages.session import Instruction, Labeling

BagFormat = Literal["ros1", "ros2"]
T = TypeVar("T")

TF_TOPIC = "/tf"
OBJECTS_TOPIC = "/objects"
CAMERA_INFO_TOPIC = "/camera/depth/camera_info"
INSTRUCTIONS_TOPIC = TOPIC_INSTRUCTIONS
INSTRUCTION_TYPE = INSTRUCTION
JOINT_STAMP_STEP_NS = 20_000  # openni_tracker calls now() per joint: stamps a few us apart
TF_LATENCY_NS = 3_000_000  # recorded this long after the stamp
SENSOR_LATENCY_NS = 5_000_000
SECOND_USER_OFFSET_M = np.array([0.0, 1.2, 0.0])  # a bystander 1.2 m to the person's left
SECOND_USER_SHARE = 0.3  # ... tracked during the first 30% of the log
OPENNI_NAME = {JOINT_INDEX[cad]: name for name, cad in OPENNI_JOINTS.items()}


@dataclass
class RobotRecording:
    """What the robot's sensors saw in one session, in the canonical frame (metres)."""

    session_id: str
    stamps_ns: np.ndarray  # (N,) int64 stamps of the robot's clock, increasing
    joint_positions: np.ndarray  # (N, 15, 3) CAD-120 joint order
    joint_rotations: np.ndarray | None = None  # (N, 15, 3, 3) joint frame -> canonical; None: identity
    object_ids: tuple[int, ...] = ()
    object_types: tuple[str, ...] = ()
    object_centroids: np.ndarray | None = None  # (N, K, 3)
    object_extents: np.ndarray | None = None  # (N, K, 3)
    ground_truth: Labeling | None = None
    user: int = 1
    instructions: tuple[Instruction, ...] = ()


@dataclass(frozen=True)
class Untidiness:
    """What to spoil. Rates are per /tf message; the other faults happen once when enabled."""

    out_of_order_rate: float = 0.0  # a message recorded after the one that follows it
    duplicate_rate: float = 0.0  # a message recorded twice
    tracker_loss_frames: int = 0  # the person lost for this many frames, mid-log
    second_user: bool = False  # a bystander tracked for a while as another user id
    id_change_after_loss: bool = False  # the person comes back from the loss under a new id
    clock_jump_s: float = 0.0  # header stamps jump by this much three quarters through
    dropped_rate: float = 0.0  # a message never recorded (its frame lacks a joint)

    @classmethod
    def every_kind(cls, rate: float) -> Untidiness:
        """All faults at once, message faults at `rate` (drops at a tenth of it): what
        `atcrf simulate robot` uses."""
        return cls(rate, rate, 20, True, True, 5.0, rate / 10)


@dataclass(frozen=True)
class BagLayout:
    """How the robot's software names and stores things; the defaults are openni_tracker's."""

    ros2_storage: Literal["mcap", "sqlite3"] = "mcap"
    objects_as_tf: bool = False  # objects as tf frames <type>_<id> (centroids only), not detections
    frame_prefix: str = ""  # "/" as tf frame ids had before ROS Hydro


@dataclass(frozen=True)
class Injected:
    """What write_robot_bag actually injected."""

    out_of_order: int = 0
    duplicates: int = 0
    lost_frames: tuple[int, ...] = ()  # 1-based frame numbers of the recording without skeleton
    second_user: int | None = None
    id_change: tuple[int, int] | None = None  # (old id, new id)
    clock_jump_ns: int = 0
    incomplete: tuple[tuple[int, int], ...] = ()  # (1-based frame, user) missing a dropped joint
    tf_messages: int = 0


@dataclass
class _TfPlan:
    """Every /tf transform to record, one row each (before serialization)."""

    frame: np.ndarray  # recording frame index 0..N-1
    user: np.ndarray
    joint: np.ndarray
    stamp: np.ndarray
    log: np.ndarray
    position: np.ndarray  # (M, 3)
    quaternion: np.ndarray  # (M, 4)


def write_robot_bag(
    path: Path,
    recording: RobotRecording,
    fmt: BagFormat = "ros1",
    untidiness: Untidiness = Untidiness(),
    seed: int = 0,
    layout: BagLayout = BagLayout(),
) -> Injected:
    """Write `recording` as a ROS1 bag file or a ROS 2 bag directory, atomically."""
    rng = np.random.default_rng(seed)
    n = len(recording.stamps_ns)
    stamps = np.asarray(recording.stamps_ns, dtype=np.int64)
    plan, injected = _plan_tf(recording, untidiness, rng)
    jump_frame = int(0.75 * n) if untidiness.clock_jump_s else n
    jump_ns = int(round(untidiness.clock_jump_s * 1e9))
    header_stamps = stamps + np.where(np.arange(n) >= jump_frame, jump_ns, 0)
    injected = replace(injected, clock_jump_ns=jump_ns if jump_frame < n else 0)
    plan.stamp = plan.stamp + np.where(plan.frame >= jump_frame, jump_ns, 0)
    path = Path(path)
    if fmt == "ros1":
        with atomic_output(path) as tmp:
            tmp.unlink()
            _write(tmp, fmt, layout, recording, plan, header_stamps, stamps)
    elif fmt == "ros2":
        _write_directory_atomically(path, lambda tmp: _write(tmp, fmt, layout, recording, plan, header_stamps, stamps))
    else:
        raise ValueError(f"unknown bag format {fmt!r}")
    return injected


def _plan_tf(recording: RobotRecording, untidiness: Untidiness, rng: np.random.Generator) -> tuple[_TfPlan, Injected]:
    n = len(recording.stamps_ns)
    positions = np.asarray(recording.joint_positions, dtype=np.float64)
    if recording.joint_rotations is None:
        quats = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), (n, N_JOINTS, 4))
    else:
        quats = matrix_to_quaternion(recording.joint_rotations)
    user = np.full(n, recording.user, dtype=np.int64)
    present = np.ones(n, dtype=bool)
    lost: tuple[int, ...] = ()
    id_change = None
    if untidiness.tracker_loss_frames:
        start = n // 2
        stop = min(n, start + untidiness.tracker_loss_frames)
        present[start:stop] = False
        lost = tuple(range(start + 1, stop + 1))
        if untidiness.id_change_after_loss:
            new_id = recording.user + 2
            user[stop:] = new_id
            id_change = (recording.user, new_id)
    frames = np.flatnonzero(present)
    second = None
    if untidiness.second_user:
        second = recording.user + 1
        bystander = np.arange(int(SECOND_USER_SHARE * n))
        frames = np.concatenate([frames, bystander])
        user = np.concatenate([user[present], np.full(len(bystander), second)])
        offsets = np.concatenate(
            [np.zeros((present.sum(), 3)), np.broadcast_to(SECOND_USER_OFFSET_M, (len(bystander), 3))]
        )
    else:
        user = user[present]
        offsets = np.zeros((len(frames), 3))
    order = np.asarray(PUBLISH_ORDER)
    rank = np.arange(N_JOINTS, dtype=np.int64)
    stamps = np.asarray(recording.stamps_ns, dtype=np.int64)
    row_stamp = (stamps[frames][:, None] + rank[None, :] * JOINT_STAMP_STEP_NS).ravel()
    plan = _TfPlan(
        frame=np.repeat(frames, N_JOINTS),
        user=np.repeat(user, N_JOINTS),
        joint=np.tile(order, len(frames)),
        stamp=row_stamp,
        log=row_stamp + TF_LATENCY_NS,
        position=(positions[frames][:, order] + offsets[:, None, :]).reshape(-1, 3),
        quaternion=np.asarray(quats)[frames][:, order].reshape(-1, 4),
    )
    by_log = np.argsort(plan.log, kind="stable")
    _take(plan, by_log)
    m = len(plan.log)
    swapped = 0
    involved = np.zeros(m, dtype=bool)
    for u in np.unique(plan.user):  # swap within one user's stream: each swap is one message late
        rows = np.flatnonzero(plan.user == u)
        swap = rng.random(len(rows) - 1) < untidiness.out_of_order_rate
        swap[1:] &= ~swap[:-1]  # no overlapping swaps
        early, late = rows[:-1][swap], rows[1:][swap]
        plan.log[early], plan.log[late] = plan.log[late].copy(), plan.log[early].copy()
        swapped += len(early)
        involved[early] = involved[late] = True
    drop = (rng.random(m) < untidiness.dropped_rate) & ~involved  # a swap stays visible as one
    incomplete = sorted({(int(f) + 1, int(u)) for f, u in zip(plan.frame[drop], plan.user[drop])})
    _take(plan, np.flatnonzero(~drop))
    m = len(plan.log)
    dup = np.flatnonzero(rng.random(m) < untidiness.duplicate_rate)
    if len(dup):
        rows = np.concatenate([np.arange(m), dup])
        _take(plan, rows)
        plan.log[m:] += 1_000  # recorded 1 us after the original
    _take(plan, np.argsort(plan.log, kind="stable"))
    injected = Injected(
        out_of_order=swapped,
        duplicates=len(dup),
        lost_frames=lost,
        second_user=second,
        id_change=id_change,
        incomplete=tuple(incomplete),
        tf_messages=len(plan.log),
    )
    return plan, injected


def _take(plan: _TfPlan, index: np.ndarray) -> None:
    for name in plan.__dataclass_fields__:
        setattr(plan, name, getattr(plan, name)[index])


def _given(value: T | None, name: str, recording: RobotRecording) -> T:
    """`value`, a field of `recording` that the messages being written need."""
    if value is None:
        raise ValueError(f"recording {recording.session_id}: {name} is None, but its bag needs it")
    return value


def _write_directory_atomically(path: Path, write) -> None:
    """Write a bag directory beside `path` and rename it into place only when complete; an
    earlier bag directory there is replaced, anything else refused."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists() and not (path / "metadata.yaml").is_file():
        raise FileExistsError(f"{path} exists and is not a ROS 2 bag directory")
    scratch = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        write(scratch / path.name)
        if path.exists():
            os.rename(path, scratch / "replaced")
        os.rename(scratch / path.name, path)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


class _Messages:
    """Builders of the messages of one bag format, from one typestore."""

    def __init__(self, fmt: BagFormat, prefix: str):
        self.ros1 = fmt == "ros1"
        self.store = ros_types.ros1_typestore() if self.ros1 else ros_types.ros2_typestore()
        self.parent = prefix + (ROS1_PARENT_FRAME if self.ros1 else ROS2_PARENT_FRAME)
        self.tf_type = ros_types.TF_MESSAGE_ROS1 if self.ros1 else ros_types.TF_MESSAGE
        self.t = self.store.types

    def serialize(self, message: Any, typename: str) -> bytes:
        if self.ros1:
            return bytes(self.store.serialize_ros1(message, typename))
        return bytes(self.store.serialize_cdr(message, typename))

    def header(self, stamp_ns: int, frame_id: str) -> Any:
        stamp = self.t["builtin_interfaces/msg/Time"](
            sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000)
        )
        if self.ros1:
            return self.t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame_id)
        return self.t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def tf(self, stamp_ns: int, children: list[str], positions: np.ndarray, quaternions: np.ndarray) -> Any:
        """One tf message with one transform per child frame."""
        t = self.t
        stamped = []
        for child, p, q in zip(children, positions, quaternions):
            transform = t["geometry_msgs/msg/Transform"](
                translation=t["geometry_msgs/msg/Vector3"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
                rotation=t["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
            )
            stamped.append(
                t["geometry_msgs/msg/TransformStamped"](
                    header=self.header(stamp_ns, self.parent), child_frame_id=child, transform=transform
                )
            )
        return t[self.tf_type](transforms=stamped)

    def detections(self, stamp_ns: int, ids, types, centroids: np.ndarray, extents: np.ndarray) -> Any:
        t = self.t
        header = self.header(stamp_ns, self.parent)
        covariance = np.zeros(36)
        items = []
        for object_id, object_type, c, e in zip(ids, types, centroids, extents):
            if not np.isfinite(c).all():
                continue
            pose = t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=float(c[0]), y=float(c[1]), z=float(c[2])),
                orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            )
            size = np.where(np.isfinite(e), e, 0.0)
            bbox = t["vision_msgs/msg/BoundingBox3D"](
                center=pose, size=t["geometry_msgs/msg/Vector3"](x=float(size[0]), y=float(size[1]), z=float(size[2]))
            )
            with_pose = t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=covariance)
            if self.ros1:
                hypothesis = t["vision_msgs/msg/ObjectHypothesisWithPose"](
                    id=OBJECT_TYPES.index(object_type), score=1.0, pose=with_pose
                )
                cloud = t["sensor_msgs/msg/PointCloud2"](
                    header=header,
                    height=0,
                    width=0,
                    fields=[],
                    is_bigendian=False,
                    point_step=0,
                    row_step=0,
                    data=np.zeros(0, dtype=np.uint8),
                    is_dense=True,
                )
                items.append(
                    t["vision_msgs/msg/Detection3D"](
                        header=header,
                        results=[hypothesis],
                        bbox=bbox,
                        source_cloud=cloud,
                        is_tracking=True,
                        tracking_id=str(object_id),
                    )
                )
            else:
                hypothesis = t["vision_msgs/msg/ObjectHypothesisWithPose"](
                    hypothesis=t["vision_msgs/msg/ObjectHypothesis"](class_id=object_type, score=1.0), pose=with_pose
                )
                items.append(
                    t["vision_msgs/msg/Detection3D"](header=header, results=[hypothesis], bbox=bbox, id=str(object_id))
                )
        return t[ros_types.DETECTION3D_ARRAY](header=header, detections=items)

    def camera_info(self, stamp_ns: int) -> Any:
        k = np.array([FX, 0.0, CX, 0.0, FY, CY, 0.0, 0.0, 1.0])
        p = np.array([FX, 0.0, CX, 0.0, 0.0, FY, CY, 0.0, 0.0, 0.0, 1.0, 0.0])
        names = ("D", "K", "R", "P") if self.ros1 else ("d", "k", "r", "p")
        matrices = dict(zip(names, (np.zeros(5), k, np.eye(3).ravel(), p)))
        roi = self.t["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        optical = "openni_depth_optical_frame" if self.ros1 else "camera_depth_optical_frame"
        return self.t[ros_types.CAMERA_INFO](
            header=self.header(stamp_ns, optical),
            height=IMAGE_HEIGHT,
            width=IMAGE_WIDTH,
            distortion_model="plumb_bob",
            binning_x=0,
            binning_y=0,
            roi=roi,
            **matrices,
        )

    def segment_labels(self, stamp_ns: int, labeling: Labeling) -> Any:
        t = self.t
        segments = [
            t["atcrf_msgs/msg/Segment"](
                start_frame=s.start_frame,
                end_frame=s.end_frame,
                sub_activity=s.sub_activity,
                affordances=list(s.affordances),
                score=float(s.score),
            )
            for s in labeling.segments
        ]
        return t["atcrf_msgs/msg/SegmentLabels"](
            header=self.header(stamp_ns, self.parent),
            method=labeling.method,
            segmentation=labeling.segmentation,
            activity=labeling.activity,
            object_ids=np.asarray(labeling.object_ids, dtype=np.uint32),
            segments=segments,
        )

    def instruction(self, stamp_ns: int, instruction: Instruction) -> Any:
        return self.t[INSTRUCTION_TYPE](
            header=self.header(stamp_ns, self.parent), kind=instruction.kind, object_id=instruction.object_id
        )


def _write(
    path: Path,
    fmt: BagFormat,
    layout: BagLayout,
    recording: RobotRecording,
    plan: _TfPlan,
    header_stamps: np.ndarray,
    clock: np.ndarray,
) -> None:
    """Serialize every message and write them in bag-time order."""
    from rosbags.rosbag1 import Writer as Ros1Writer
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Ros2Writer

    build = _Messages(fmt, layout.frame_prefix)
    objects_as_tf = layout.objects_as_tf
    if build.ros1:
        writer: Ros1Writer | Ros2Writer = Ros1Writer(path)
    else:
        storage = StoragePlugin.MCAP if layout.ros2_storage == "mcap" else StoragePlugin.SQLITE3
        writer = Ros2Writer(path, version=9, storage_plugin=storage)
    typenames = {TF_TOPIC: build.tf_type, CAMERA_INFO_TOPIC: ros_types.CAMERA_INFO}
    if recording.object_ids and not objects_as_tf:
        typenames[OBJECTS_TOPIC] = ros_types.DETECTION3D_ARRAY
    if recording.ground_truth is not None:
        typenames[SIMULATED_GROUND_TRUTH_TOPIC] = "atcrf_msgs/msg/SegmentLabels"
    if recording.instructions:
        typenames[INSTRUCTIONS_TOPIC] = INSTRUCTION_TYPE
    # (bag time, topic rank, row) for every message; sorted, this is the recording order.
    n = len(header_stamps)
    sensor_log = clock + SENSOR_LATENCY_NS
    events = [np.stack([plan.log, np.zeros(len(plan.log), np.int64), np.arange(len(plan.log))], axis=1)]
    events.append(np.stack([sensor_log, np.ones(n, np.int64), np.arange(n)], axis=1))
    if recording.object_ids:
        events.append(np.stack([sensor_log, np.full(n, 2, np.int64), np.arange(n)], axis=1))
    if recording.ground_truth is not None:
        events.append(np.array([[clock[0], 3, 0]], dtype=np.int64))
    # an instruction is stamped in the headers' clock (with the clock jump of the frame it falls in),
    # recorded as it is given
    instruction_stamps = np.array([i.stamp_ns for i in recording.instructions], dtype=np.int64)
    falls_in = np.clip(np.searchsorted(clock, instruction_stamps), 0, n - 1)
    instruction_headers = instruction_stamps + header_stamps[falls_in] - clock[falls_in]
    if len(instruction_stamps):
        rows = np.arange(len(instruction_stamps))
        events.append(np.stack([instruction_stamps + SENSOR_LATENCY_NS, np.full(len(rows), 4), rows], axis=1))
    order = np.concatenate(events)
    order = order[np.lexsort((order[:, 2], order[:, 1], order[:, 0]))]
    topic_of_rank = (
        TF_TOPIC,
        CAMERA_INFO_TOPIC,
        TF_TOPIC if objects_as_tf else OBJECTS_TOPIC,
        SIMULATED_GROUND_TRUTH_TOPIC,
        INSTRUCTIONS_TOPIC,
    )
    object_frames = [f"{layout.frame_prefix}{t}_{i}" for i, t in zip(recording.object_ids, recording.object_types)]
    no_rotation = np.broadcast_to([0.0, 0.0, 0.0, 1.0], (len(object_frames), 4))
    children = [
        [layout.frame_prefix + joint_frame_name(OPENNI_NAME[j], u) for j in range(N_JOINTS)]
        for u in range(int(plan.user.max(initial=0)) + 1)
    ]
    writer.open()
    try:
        connections = {
            topic: writer.add_connection(topic, typename, typestore=build.store)
            for topic, typename in typenames.items()
        }
        for log_ns, rank, row in order.tolist():
            topic = topic_of_rank[rank]
            if rank == 0:
                message = build.tf(
                    int(plan.stamp[row]),
                    [children[plan.user[row]][plan.joint[row]]],
                    plan.position[row : row + 1],
                    plan.quaternion[row : row + 1],
                )
            elif rank == 1:
                message = build.camera_info(int(header_stamps[row]))
            elif rank == 2 and objects_as_tf:
                centroids = _given(recording.object_centroids, "object_centroids", recording)[row]
                known = np.isfinite(centroids).all(axis=1)
                message = build.tf(
                    int(header_stamps[row]),
                    [f for f, ok in zip(object_frames, known) if ok],
                    centroids[known],
                    no_rotation[known],
                )
            elif rank == 2:
                message = build.detections(
                    int(header_stamps[row]),
                    recording.object_ids,
                    recording.object_types,
                    _given(recording.object_centroids, "object_centroids", recording)[row],
                    _given(recording.object_extents, "object_extents", recording)[row],
                )
            elif rank == 3:
                message = build.segment_labels(
                    int(header_stamps[0]), _given(recording.ground_truth, "ground_truth", recording)
                )
            else:
                message = build.instruction(int(instruction_headers[row]), recording.instructions[row])
            writer.write(connections[topic], log_ns, build.serialize(message, typenames[topic]))
    finally:
        writer.close()
