"""The canonical session MCAP: round trip, determinism, ROS 2 readability, bad files."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from stages.errors import InputError
from stages.session import Labeling, SegmentLabel, Session, SessionInfo
from stages.session_mcap import read_session_mcap, write_session_mcap


def make_session(n: int = 40, k: int = 2, seed: int = 0) -> Session:
    rng = np.random.default_rng(seed)
    return Session(
        info=SessionInfo(
            "0510175411",
            "Subject1",
            "making_cereal",
            tuple(range(1, k + 1)),
            ("bowl", "box")[:k],
            "cad120",
            "d" * 64,
            14.0,
        ),
        frames=np.arange(1, n + 1),
        stamps_ns=(np.arange(n) * 1e9 / 14).astype(np.int64),
        tracked=np.ones(n, bool),
        joint_positions=rng.normal(size=(n, 15, 3)),
        joint_confidence=np.ones((n, 15)),
        joint_orientations=rng.normal(size=(n, 11, 9)),
        orientation_confidence=np.ones((n, 11)),
        object_boxes=rng.normal(size=(n, k, 4)),
        object_transforms=rng.normal(size=(n, k, 6)),
        object_centroids=rng.normal(size=(n, k, 3)),
        object_extents=np.full((n, k, 3), np.nan),
        object_flags=np.ones((n, k), np.uint8),
        ground_truth=Labeling(
            "ground_truth",
            "ground_truth",
            "making_cereal",
            tuple(range(1, k + 1)),
            (
                SegmentLabel(1, 20, "reaching", ("reachable", "stationary")[:k]),
                SegmentLabel(21, n, "moving", ("movable", "stationary")[:k]),
            ),
        ),
    )


def test_round_trip_is_exact(tmp_path: Path) -> None:
    s = make_session()
    write_session_mcap(tmp_path / "s.mcap", s)
    r = read_session_mcap(tmp_path / "s.mcap")
    assert r.info == s.info
    assert r.ground_truth == s.ground_truth
    for name in (
        "frames",
        "stamps_ns",
        "joint_positions",
        "joint_orientations",
        "object_boxes",
        "object_centroids",
        "object_extents",
    ):
        assert np.array_equal(getattr(r, name), getattr(s, name), equal_nan=True), name


def test_same_session_same_bytes(tmp_path: Path) -> None:
    s = make_session()
    write_session_mcap(tmp_path / "a.mcap", s)
    write_session_mcap(tmp_path / "b.mcap", s)
    digest = [hashlib.sha256((tmp_path / n).read_bytes()).hexdigest() for n in ("a.mcap", "b.mcap")]
    assert digest[0] == digest[1]


def test_rosbags_reads_it_as_ros2(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    write_session_mcap(tmp_path / "s.mcap", make_session(n=10))
    with AnyReader([tmp_path / "s.mcap"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {"/session": 1, "/labels/ground_truth": 1, "/skeleton": 10, "/objects": 10}
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)


def test_garbage_file_is_an_input_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap at all")
    with pytest.raises(InputError, match="bad.mcap"):
        read_session_mcap(bad)


def test_failed_write_leaves_nothing(tmp_path: Path) -> None:
    s = make_session()
    s.joint_confidence = np.ones((3, 15))  # wrong shape: validate() refuses
    with pytest.raises(ValueError):
        write_session_mcap(tmp_path / "s.mcap", s)
    assert list(tmp_path.iterdir()) == []


def test_written_file_has_the_usual_mode(tmp_path: Path) -> None:
    import os
    import stat

    write_session_mcap(tmp_path / "s.mcap", make_session(n=5))
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE((tmp_path / "s.mcap").stat().st_mode) == 0o666 & ~mask
