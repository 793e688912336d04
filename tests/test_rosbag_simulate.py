"""Simulated robot logs from the scripted world, and `atcrf simulate robot` into `atcrf convert rosbag`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main
from stages.ingest.robot_simulation import CLOCK_START_NS, FIRST_PERFORMANCE, recording_from_video, simulate_robot_logs
from stages.ingest.rosbag import read_rosbag
from stages.ingest.simulate import SimulationConfig, simulate_video
from stages.session_mcap import read_session_mcap


@pytest.fixture(scope="module")
def video():
    return simulate_video(
        SimulationConfig(seed=0, depth=False), 1, "arranging_objects", FIRST_PERFORMANCE
    )  # robot log 0's


def test_recording_keeps_the_motion_and_the_segments_times(video) -> None:
    rec = recording_from_video(video, "log", 14.0, CLOCK_START_NS)
    n = len(rec.stamps_ns)
    assert n == int((video.n_frames - 1) / 14.0 * 30.0) + 1
    assert np.allclose(rec.joint_positions[0] * 1000, [[p[2], -p[0], p[1]] for p in video.noisy_joints_mm[0]])
    segments = rec.ground_truth.segments
    assert segments[0].start_frame == 1 and segments[-1].end_frame == n
    assert all(a.end_frame + 1 == b.start_frame for a, b in zip(segments, segments[1:]))
    for source, robot in zip(video.segments, segments):  # same start times, within a robot frame
        assert abs((robot.start_frame - 1) / 30.0 - (source.start_frame - 1) / 14.0) < 1 / 30.0
    assert np.allclose(np.linalg.det(rec.joint_rotations), 1.0, atol=1e-4)
    lost = video.tracker_failed[np.minimum(np.floor(np.arange(n) * 14.0 / 30.0).astype(int), video.n_frames - 1)]
    assert np.isnan(rec.object_centroids[lost]).all() and np.isfinite(rec.object_centroids[~lost]).all()


def test_simulated_logs_convert_to_what_was_recorded(tmp_path: Path, video) -> None:
    (log,) = simulate_robot_logs(tmp_path, "ros1", sessions=1, seed=0, untidiness_rate=0.0)
    assert log.path == tmp_path / "robot_000_arranging_objects.bag"
    rec = recording_from_video(video, "x", 14.0, CLOCK_START_NS)
    session, report = read_rosbag(log.path)
    assert session.n_frames == len(rec.stamps_ns) == log.frames and session.tracked.all()
    assert np.allclose(session.joint_positions, rec.joint_positions, rtol=0, atol=1e-6)
    assert session.ground_truth.segments == rec.ground_truth.segments
    assert (session.info.simulated, session.info.activity, session.info.object_types) == (
        True,
        "arranging_objects",
        video.object_types,
    )
    detected = np.isfinite(rec.object_centroids).all(axis=-1)
    assert np.allclose(session.object_centroids[detected], rec.object_centroids[detected], rtol=0, atol=1e-12)
    assert (report.out_of_order, report.duplicates, report.gaps) == (0, 0, [])


def test_simulate_robot_then_convert_on_the_command_line(tmp_path: Path, capsys) -> None:
    assert main(["simulate", "robot", str(tmp_path / "logs"), "--format", "ros2", "--seed", "5"]) == 0
    first = (tmp_path / "logs" / "robot_000_arranging_objects" / "metadata.yaml").read_bytes()
    assert (
        main(["simulate", "robot", str(tmp_path / "logs"), "--format", "ros2", "--seed", "5"]) == 0
    )  # rewrites in place
    assert (tmp_path / "logs" / "robot_000_arranging_objects" / "metadata.yaml").read_bytes() == first
    capsys.readouterr()
    assert (
        main(
            [
                "convert",
                "rosbag",
                str(tmp_path / "logs" / "robot_000_arranging_objects"),
                "--out",
                str(tmp_path / "out"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    for expected in (
        "out of order",
        "duplicates",
        "marked lost",
        "user id changed 1 -> 3",
        "clock jump",
        "ground truth: simulated",
    ):
        assert expected in out
    session = read_session_mcap(tmp_path / "out" / "robot_000_arranging_objects.mcap")
    assert session.info.simulated and (~session.tracked).sum() >= 20
