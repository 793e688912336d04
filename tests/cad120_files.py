"""Tiny CAD-120 videos written in the dataset's text formats, for reader tests to corrupt.

A video: a standing skeleton whose right hand reaches an object (frames 1-10), carries it
(11-20) and places it (21-30); object 1 moves with the hand, object 2 stays on the table. With
`depth=True` a Depth_<f>.png per frame shows the objects as cubes in front of a wall, and the
boxes include some wall around each cube.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stages.geometry import openni_mm_to_pixel

VIDEO_ID = "0510175411"
N_FRAMES = 30
WALL_MM = 3500.0
CUBE_MM = 80.0  # edge of the object cubes
HAND_OFFSET_MM = np.array([0.0, -20.0, 0.0])  # cube centre relative to the hand while held
SEGMENTS = (
    (1, 10, "reaching", ("reachable", "stationary")),
    (11, 20, "moving", ("movable", "stationary")),
    (21, 30, "placing", ("placeable", "stationary")),
)


@dataclass(frozen=True)
class WrittenVideo:
    annotation_dir: Path
    video_id: str
    skeleton: Path
    objects: tuple[Path, ...]
    activity_label: Path
    labeling: Path
    joints_mm: np.ndarray  # (N, 15, 3) OpenNI millimetres as written
    object_centres_mm: np.ndarray  # (N, 2, 3) true cube centres
    boxes: np.ndarray  # (N, 2, 4) as written


def _joints(n: int) -> np.ndarray:
    """A standing person 2.2 m away; the right hand goes to object 1, carries it up, puts it down."""
    base = np.array(
        [
            [0, 600, 2200],
            [0, 400, 2200],
            [0, 150, 2200],
            [-180, 380, 2200],
            [-250, 120, 2200],
            [180, 380, 2200],
            [250, 120, 2150],
            [-100, -100, 2200],
            [-100, -500, 2200],
            [100, -100, 2200],
            [100, -500, 2200],
            [-280, -100, 2150],
            [300, -100, 2000],
            [-100, -900, 2200],
            [100, -900, 2200],
        ],
        dtype=float,
    )
    joints = np.repeat(base[None], n, axis=0)
    t = np.arange(n)
    lift = np.clip(np.minimum(t - 10, 20 - t), 0, None) * 30.0  # up and down while carrying
    joints[:, 12, 1] += lift
    return joints


def _object_centres(joints: np.ndarray) -> np.ndarray:
    n = len(joints)
    centres = np.empty((n, 2, 3))
    centres[:, 0] = joints[0, 12] + HAND_OFFSET_MM
    carried = slice(10, 20)
    centres[carried, 0] = joints[carried, 12] + HAND_OFFSET_MM
    centres[20:, 0] = joints[19, 12] + HAND_OFFSET_MM
    centres[:, 1] = [-300.0, -80.0, 1900.0]
    return centres


def _front_face_px(centres: np.ndarray) -> tuple[np.ndarray, ...]:
    """Pixel corners u0, v0, u1, v1 of the cubes' front faces (centres (..., 3) OpenNI mm)."""
    half = CUBE_MM / 2
    u0, v0 = openni_mm_to_pixel(centres + [-half, half, -half])
    u1, v1 = openni_mm_to_pixel(centres + [half, -half, -half])
    return u0, v0, u1, v1


def _boxes(centres: np.ndarray, margin_px: float = 8.0) -> np.ndarray:
    u0, v0, u1, v1 = _front_face_px(centres)
    return np.stack([u0 - margin_px, v0 - margin_px, u1 + margin_px, v1 + margin_px], axis=-1).round()


def render_depth(centres_mm: np.ndarray) -> np.ndarray:
    """480 x 640 uint16 depth (mm): a wall and the front faces of the cubes."""
    depth = np.full((480, 640), WALL_MM)
    for c in centres_mm:
        u0, v0, u1, v1 = _front_face_px(c)
        ys, xs = slice(int(np.ceil(v0)), int(np.floor(v1)) + 1), slice(int(np.ceil(u0)), int(np.floor(u1)) + 1)
        depth[ys, xs] = np.minimum(depth[ys, xs], c[2] - CUBE_MM / 2)
    return depth.round().astype(np.uint16)


def _skeleton_lines(frames: np.ndarray, joints: np.ndarray) -> list[str]:
    lines = []
    orientation = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    for f, pose in zip(frames, joints):
        values: list[float] = [int(f)]
        for j in range(11):
            values += orientation + [1] + list(pose[j]) + [1]
        for j in range(11, 15):
            values += list(pose[j]) + [1]
        lines.append(",".join(f"{v:g}" for v in values) + ",")
    return lines


def write_video(
    root: Path,
    subject: int = 1,
    activity_folder: str = "making_cereal",
    activity_token: str = "making",
    video_id: str = VIDEO_ID,
    object_types: tuple[str, str] = ("bowl", "box"),
    depth: bool = False,
    depth_scale: float = 1.0,
    object_trailing_comma: bool = True,
) -> WrittenVideo:
    """Write one valid video below root (appending to the folder's label files)."""
    folder = Path(root) / f"Subject{subject}_annotations" / activity_folder
    folder.mkdir(parents=True, exist_ok=True)
    frames = np.arange(1, N_FRAMES + 1)
    joints = _joints(N_FRAMES)
    centres = _object_centres(joints)
    boxes = _boxes(centres)
    skeleton = folder / f"{video_id}.txt"
    skeleton.write_text("\n".join(_skeleton_lines(frames, joints)) + "\nEND\n")
    objects = []
    for k in range(2):
        rows = [
            ",".join(f"{v:g}" for v in [f, k + 1, *boxes[i, k], 1, 0, 0, 0, 1, 0])
            + ("," if object_trailing_comma else "")
            for i, f in enumerate(frames)
        ]
        path = folder / f"{video_id}_obj{k + 1}.txt"
        path.write_text("\n".join(rows) + "\nEND\n")
        objects.append(path)
    activity_label = folder / "activityLabel.txt"
    with open(activity_label, "a") as f:
        f.write(f"{video_id},{activity_token},subject{subject},1:{object_types[0]},2:{object_types[1]},\n")
    labeling = folder / "labeling.txt"
    with open(labeling, "a") as f:
        for start, end, sub, affordances in SEGMENTS:
            f.write(f"{video_id},{start},{end},{sub},{','.join(affordances)}\n")
    if depth:
        from PIL import Image

        images = Path(root) / f"Subject{subject}_rgbd_images" / activity_folder / video_id
        images.mkdir(parents=True, exist_ok=True)
        for i, f in enumerate(frames):
            units = (render_depth(centres[i]) / depth_scale).round().astype(np.uint16)
            Image.fromarray(units).save(images / f"Depth_{f}.png")
    return WrittenVideo(folder, video_id, skeleton, tuple(objects), activity_label, labeling, joints, centres, boxes)


def write_rawtext(
    root: Path, written: WrittenVideo, frames: int, subject: int = 1, activity_folder: str = "making_cereal"
) -> Path:
    """`<video_id>_rgbd.txt` for the first `frames` frames (R, G, B zero, depth as rendered)."""
    folder = Path(root) / f"Subject{subject}_rgbd_rawtext" / activity_folder
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{written.video_id}_rgbd.txt"
    with open(path, "w") as f:
        for i in range(frames):
            pixels = np.zeros((480, 640, 4), dtype=np.int64)
            pixels[..., 3] = render_depth(written.object_centres_mm[i])
            f.write(f"{i + 1}," + ",".join(map(str, pixels.ravel())) + ",\n")
        f.write("END\n")
    return path
