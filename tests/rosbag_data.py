"""Robot recordings for the rosbag tests: a person standing and moving smoothly, two objects."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from schemas.vocab import JOINT_INDEX, N_JOINTS
from stages.ingest.robot_bag_writer import BagLayout, RobotRecording, write_robot_bag
from stages.session import Labeling, SegmentLabel

# A standing person 2.2 m in front of the sensor, canonical metres (x depth, y left, z up).
STANDING = {
    "HEAD": (2.2, 0.0, 1.60),
    "NECK": (2.2, 0.0, 1.45),
    "TORSO": (2.2, 0.0, 1.20),
    "LEFT_SHOULDER": (2.2, 0.20, 1.45),
    "LEFT_ELBOW": (2.2, 0.25, 1.20),
    "RIGHT_SHOULDER": (2.2, -0.20, 1.45),
    "RIGHT_ELBOW": (2.2, -0.25, 1.20),
    "LEFT_HIP": (2.2, 0.10, 0.95),
    "LEFT_KNEE": (2.2, 0.10, 0.50),
    "RIGHT_HIP": (2.2, -0.10, 0.95),
    "RIGHT_KNEE": (2.2, -0.10, 0.50),
    "LEFT_HAND": (2.0, 0.25, 1.00),
    "RIGHT_HAND": (2.0, -0.25, 1.00),
    "LEFT_FOOT": (2.2, 0.10, 0.05),
    "RIGHT_FOOT": (2.2, -0.10, 0.05),
}
START_NS = 1_700_000_000_123_456_789
PERIOD_NS = 33_333_333  # 30 Hz


def recording(n: int = 240, session_id: str = "robot_log") -> RobotRecording:
    """n frames at 30 Hz: the person sways, the right hand reaches, the cup follows the hand."""
    t = np.arange(n) / 30.0
    base = np.array([STANDING[j] for j in sorted(STANDING, key=JOINT_INDEX.__getitem__)])
    sway = np.stack([0.05 * np.sin(0.5 * t), 0.1 * np.sin(0.3 * t), np.zeros(n)], axis=1)
    positions = base[None] + sway[:, None, :]
    reach = np.stack([-0.3 * np.sin(1.1 * t) ** 2, 0.1 * np.sin(0.7 * t), 0.2 * np.sin(0.9 * t)], axis=1)
    positions[:, JOINT_INDEX["RIGHT_HAND"]] += reach
    angle = 0.4 * np.sin(0.8 * t)[:, None] + np.linspace(0, 0.3, N_JOINTS)[None, :]
    c, s = np.cos(angle), np.sin(angle)
    rotations = np.zeros((n, N_JOINTS, 3, 3))
    rotations[..., 0, 0], rotations[..., 0, 1], rotations[..., 1, 0], rotations[..., 1, 1] = c, -s, s, c
    rotations[..., 2, 2] = 1.0
    cup = positions[:, JOINT_INDEX["RIGHT_HAND"]] + [0.0, 0.0, -0.05]
    bowl = np.broadcast_to([1.9, 0.3, 0.8], (n, 3))
    labels = Labeling(
        method="ground_truth",
        segmentation="ground_truth",
        activity="making_cereal",
        object_ids=(1, 2),
        segments=(
            SegmentLabel(1, n // 2, "reaching", ("reachable", "stationary")),
            SegmentLabel(n // 2 + 1, n, "moving", ("movable", "stationary")),
        ),
    )
    return RobotRecording(
        session_id=session_id,
        stamps_ns=START_NS + np.arange(n, dtype=np.int64) * PERIOD_NS,
        joint_positions=positions,
        joint_rotations=rotations,
        object_ids=(1, 2),
        object_types=("cup", "bowl"),
        object_centroids=np.stack([cup, bowl], axis=1),
        object_extents=np.broadcast_to([0.08, 0.08, 0.12], (n, 2, 3)).copy(),
        ground_truth=labels,
    )


KINDS = ("ros1", "ros2-sqlite3", "ros2-mcap", "mcap")


def make_log(tmp_path: Path, kind: str) -> tuple[Path, Path]:
    """(the log to convert, its storage file), a small simulated robot log of `kind`."""
    if kind == "ros1":
        log = tmp_path / "robot.bag"
        write_robot_bag(log, recording(60), "ros1")
        return log, log
    storage = "sqlite3" if kind == "ros2-sqlite3" else "mcap"
    folder = tmp_path / "robot"
    write_robot_bag(folder, recording(60), "ros2", layout=BagLayout(ros2_storage=storage))
    part = next(p for p in folder.iterdir() if p.suffix in (".db3", ".mcap"))
    if kind == "mcap":  # a bare robot MCAP file
        bare = tmp_path / "robot.mcap"
        shutil.copyfile(part, bare)
        shutil.rmtree(folder)
        return bare, bare
    return folder, part
