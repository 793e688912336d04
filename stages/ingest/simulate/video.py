"""One simulated video: its truth (`SimulatedVideo`) and `simulate_video`, which builds it.

Each video draws from its own random streams, seeded by (seed, subject, activity, index) only, so
videos can be simulated in parallel and one video's content never changes when the corpus grows.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from schemas.vocab import ACTIVITY_INDEX, JOINT_INDEX
from stages.geometry import openni_mm_to_pixel
from stages.session import SegmentLabel

from . import scripts as S
from .config import SimulationConfig
from .motion import joint_orientations, pose_skeleton
from .performance import attach_held_objects, perform
from .scene import Scene, build_scene, rotation_x, rotation_y, rotation_z
from .sensor import skeleton_noise, track_boxes
from .subjects import BodyDims, subject_style, video_style

POSITION_DECIMALS = 3  # mm, as written to the skeleton file
ORIENTATION_DECIMALS = 6
LEADING_FRAMES = (20, 50)  # unlabelled frames before the first segment, when there are some


@dataclass
class SimulatedVideo:
    """The truth of one video (camera frame, OpenNI mm; N frames, K objects).

    noisy_joints_mm, orientations, confidences, tracked_boxes and transforms are exactly what the
    CAD-120 files hold (already rounded to the written precision)."""

    video_id: str
    subject: int
    activity: str
    object_ids: tuple[int, ...]
    object_types: tuple[str, ...]
    segments: list[SegmentLabel]  # 1-based inclusive frames
    true_joints_mm: np.ndarray  # (N, 15, 3)
    noisy_joints_mm: np.ndarray  # (N, 15, 3)
    orientations: np.ndarray  # (N, 11, 9) row-major, columns of each matrix are the joint's axes
    joint_confidence: np.ndarray  # (N, 15) int
    orientation_confidence: np.ndarray  # (N, 11) int
    true_object_centroids_mm: np.ndarray  # (N, K, 3)
    object_rotations: np.ndarray  # (N, K, 3, 3) camera frame, columns = the object's axes
    object_sizes_mm: np.ndarray  # (K, 3) full extents along the object's axes
    true_boxes: np.ndarray  # (N, K, 4) px x1, y1, x2, y2 of the projected object
    tracked_boxes: np.ndarray  # (N, K, 4) px, integer-valued
    transforms: np.ndarray  # (N, K, 6)
    tracker_failed: np.ndarray  # (N, K) bool: a loss or drift episode
    held_by: np.ndarray  # (N, K) int8: -1 none, 0 left hand, 1 right hand
    door_angle: np.ndarray  # (N,) radians (0 when there is no microwave)
    scene: Scene  # room geometry and the camera pose, for the depth renderer
    global_transform: np.ndarray  # (4, 4)
    height_mm: float
    seed: tuple[int, ...]  # entropy of the video's random streams

    @property
    def n_frames(self) -> int:
        return len(self.true_joints_mm)

    @property
    def first_labelled_frame(self) -> int:
        return self.segments[0].start_frame


def video_id_for(seed: int, subject: int, activity: str, index: int) -> str:
    """A 10-digit CAD-120-like id MMDDhhmmss, unique within a corpus by construction: the
    (subject, activity) pair picks the day and hour, the index the minute and second."""
    h = np.random.default_rng([seed, 104729]).integers(0, 1 << 30, 2)
    slot = (int(subject) * 10 + ACTIVITY_INDEX[activity]) * 37 + int(h[0]) % 672
    day, hour = divmod(slot % 672, 24)
    offset = int(np.random.default_rng([seed, subject, ACTIVITY_INDEX[activity]]).integers(3600))
    minute, second = divmod((offset + index) % 3600, 60)
    month = 1 + int(h[1]) % 12
    return f"{month:02d}{day + 1:02d}{hour:02d}{minute:02d}{second:02d}"


def _object_rotations(plan) -> np.ndarray:
    """(N, K, 3, 3) room-frame object rotations: yaw on the table, then the drink and pour tilts."""
    yaw = np.broadcast_to(plan.object_yaw, plan.tilt_x.shape)
    return rotation_z(plan.tilt_z) @ rotation_x(plan.tilt_x) @ rotation_y(yaw)


def project_boxes(centroids: np.ndarray, rotations: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """(N, K, 4) pixel boxes around the projected corners of oriented boxes (camera frame)."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    local = signs[None, :, :] * (sizes[:, None, :] / 2)  # (K, 8, 3)
    corners = centroids[:, :, None, :] + np.einsum("nkij,kcj->nkci", rotations, local)
    u, v = openni_mm_to_pixel(corners)
    return np.stack([u.min(-1), v.min(-1), u.max(-1), v.max(-1)], -1)


def _segments(script: S.Script, bounds: list[tuple[int, int]], leading: int) -> list[SegmentLabel]:
    k = len(script.object_types)
    out = []
    for step, (start, n) in zip(script.steps, bounds):
        if start < leading:
            continue
        out.append(SegmentLabel(start + 1, start + n, step.sub_activity, step.affordances(k)))
    return out


def simulate_video(
    config: SimulationConfig,
    subject: int,
    activity: str,
    index: int,
    carry_to_door: bool = False,
    pass_door: bool = False,
) -> SimulatedVideo:
    """Simulate video `index` of `activity` by `subject` (deterministic for config.seed).
    `carry_to_door`: microwaving_food carries the food to the microwave and opens its door with
    it in the hand (the robot simulator's door scenario; CAD-120's videos open it first,
    empty-handed). `pass_door`: arranging_objects carries an object to the microwave's door and
    sets it down there without opening it (the door scenario's distractor; scripts.build_script)."""
    if activity not in ACTIVITY_INDEX:
        raise ValueError(f"unknown activity {activity!r} (expected one of {', '.join(ACTIVITY_INDEX)})")
    entropy = (int(config.seed), int(subject), ACTIVITY_INDEX[activity], int(index))
    streams = np.random.SeedSequence(list(entropy)).spawn(6)
    rng_style, rng_script, rng_scene, rng_motion, rng_skel, rng_box = (np.random.default_rng(s) for s in streams)
    style = video_style(subject_style(subject, config.style_spread), rng_style)
    script = S.build_script(activity, style, rng_script, config, carry_to_door, pass_door)
    leading = 0
    if rng_style.random() < config.leading_unlabelled_probability:
        leading = int(rng_style.integers(LEADING_FRAMES[0], LEADING_FRAMES[1] + 1))
        script = replace(
            script, steps=(S.Step("null", S.A_NULL),) + script.steps, durations=(leading,) + script.durations
        )
    scene = build_scene(rng_scene, style, script.has_microwave, config.kinect_pose_jitter)
    plan = perform(scene, style, script, rng_motion, config.rate_hz)
    body = BodyDims(style.height_mm)
    pose = pose_skeleton(
        body,
        scene.person_base,
        plan.hand_targets,
        plan.active_hand,
        style.sway_mm,
        float(rng_motion.uniform(0, 2 * np.pi)),
        plan.rest_weight,
        plan.rest_points,
    )
    joints_room = pose["joints"]
    hands = joints_room[:, [JOINT_INDEX["LEFT_HAND"], JOINT_INDEX["RIGHT_HAND"]]]
    centroids_room = attach_held_objects(plan, hands)
    cam = scene.camera
    n = len(joints_room)
    true_joints = cam.room_to_camera(joints_room)
    centroids = cam.room_to_camera(centroids_room)
    rotations = cam.rotation_to_camera(_object_rotations(plan))
    hand_holds = np.stack([np.any(plan.held_by == 0, 1), np.any(plan.held_by == 1, 1)], -1)
    noisy, conf, ori_conf = skeleton_noise(true_joints, hand_holds, config, rng_skel)
    noisy = np.round(noisy, POSITION_DECIMALS)
    orient = joint_orientations(noisy, pose["head_yaw"], pose["head_pitch"]).reshape(n, 11, 9)
    orient = np.round(orient, ORIENTATION_DECIMALS)
    true_boxes = project_boxes(centroids, rotations, plan.object_sizes)
    moving = plan.held_by >= 0
    if scene.microwave is not None:
        door_moving = np.abs(np.gradient(plan.door_angle)) > 1e-4 if n > 1 else np.zeros(n, bool)
        moving[:, list(script.object_types).index("microwave")] |= door_moving
    tracked, transforms, failed = track_boxes(true_boxes, moving, config, rng_box)
    k = len(script.object_types)
    return SimulatedVideo(
        video_id=video_id_for(config.seed, subject, activity, index),
        subject=int(subject),
        activity=activity,
        object_ids=tuple(range(1, k + 1)),
        object_types=script.object_types,
        segments=_segments(script, plan.segment_bounds, leading),
        true_joints_mm=true_joints,
        noisy_joints_mm=noisy,
        orientations=orient,
        joint_confidence=conf,
        orientation_confidence=ori_conf,
        true_object_centroids_mm=centroids,
        object_rotations=rotations,
        object_sizes_mm=plan.object_sizes,
        true_boxes=true_boxes,
        tracked_boxes=tracked,
        transforms=transforms,
        tracker_failed=failed,
        held_by=plan.held_by,
        door_angle=plan.door_angle,
        scene=scene,
        global_transform=cam.global_transform(),
        height_mm=style.height_mm,
        seed=entropy,
    )
