"""Robot logs written by the bag writer convert back to exactly what was recorded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cad120_files import write_video
from rosbag_data import recording

from schemas import messages as m
from stages.ingest.cad120 import convert_video, find_videos
from stages.ingest.robot_bag_writer import BagLayout, write_robot_bag
from stages.ingest.rosbag import convert_rosbag, read_rosbag
from stages.ingest.rosbag_profile import ObjectsSection, RosbagProfile
from stages.session_mcap import read_session_mcap

N = 90
SUFFIX = {"ros1": ".bag", "ros2": ""}


def bag_path(tmp: Path, fmt: str, name: str = "kitchen_run") -> Path:
    return tmp / f"{name}{SUFFIX[fmt]}"


@pytest.fixture(scope="module", params=["ros1", "ros2"])
def clean_bag(request, tmp_path_factory) -> tuple[str, Path]:
    path = bag_path(tmp_path_factory.mktemp(request.param), request.param)
    write_robot_bag(path, recording(N), request.param)
    return request.param, path


def tf_translations(path: Path) -> dict[tuple[int, str], tuple[float, float, float]]:
    """(stamp, child frame) -> translation, read straight from the bag with rosbags."""
    from rosbags.highlevel import AnyReader

    out = {}
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == "/tf"]
        for conn, _, raw in reader.messages(connections=conns):
            for tr in reader.deserialize(raw, conn.msgtype).transforms:
                t = tr.transform.translation
                out[(tr.header.stamp.sec * 10**9 + tr.header.stamp.nanosec, tr.child_frame_id)] = (t.x, t.y, t.z)
    return out


def test_skeleton_equals_the_tf_translations(clean_bag, tmp_path: Path) -> None:
    fmt, path = clean_bag
    rec = recording(N)
    out, _, report = convert_rosbag(path, tmp_path)
    assert out == tmp_path / "kitchen_run.mcap"
    session = read_session_mcap(out)
    assert session.info.session_id == "kitchen_run"
    assert np.array_equal(session.frames, np.arange(1, N + 1))
    assert np.array_equal(session.stamps_ns, rec.stamps_ns)
    assert session.tracked.all()
    tf = tf_translations(path)
    head = np.array([tf[(int(s), "head_1")] for s in session.stamps_ns])
    right_hand = np.array([tf[(int(s) + 8 * 20_000, "right_hand_1")] for s in session.stamps_ns])  # 9th published
    assert np.allclose(session.joint_positions[:, 0], head, rtol=0, atol=1e-6)
    assert np.allclose(session.joint_positions[:, 12], right_hand, rtol=0, atol=1e-6)
    assert np.allclose(session.joint_positions, rec.joint_positions, rtol=0, atol=1e-6)
    # Orientations: the tf rotation as a row-major matrix, for the 11 oriented joints.
    assert np.allclose(session.joint_orientations, rec.joint_rotations[:, :11].reshape(N, 11, 9), rtol=0, atol=1e-9)
    assert (session.joint_confidence == 1).all()
    assert (report.out_of_order, report.duplicates, report.gaps, report.clock_jumps) == (0, 0, [], [])
    assert report.followed == (1,) and report.users == {1: N}
    assert report.messages_read == report.messages_claimed


def test_objects_labels_and_info(clean_bag, tmp_path: Path) -> None:
    _, path = clean_bag
    rec = recording(N)
    session = read_session_mcap(convert_rosbag(path, tmp_path)[0])
    info = session.info
    assert (info.object_ids, info.object_types) == ((1, 2), ("cup", "bowl"))
    assert (info.source, info.simulated, info.subject, info.activity) == ("rosbag", True, "robot", "making_cereal")
    assert info.rate_hz == pytest.approx(30.0, abs=1e-3)
    assert any("row-major" in note for note in info.notes)
    assert np.allclose(session.object_centroids, rec.object_centroids, rtol=0, atol=1e-12)
    assert np.allclose(session.object_extents, rec.object_extents, rtol=0, atol=1e-12)
    assert (session.object_flags == m.FLAG_CENTROID | m.FLAG_EXTENT).all()
    assert session.ground_truth.segments == rec.ground_truth.segments
    assert session.ground_truth.object_ids == (1, 2)


def test_same_topics_and_schemas_as_a_cad120_session(clean_bag, tmp_path: Path) -> None:
    from mcap.reader import make_reader

    write_video(tmp_path / "cad")
    (ref,) = find_videos(tmp_path / "cad")
    cad_out = tmp_path / "cad.mcap"
    convert_video(ref, cad_out)
    robot_out = convert_rosbag(clean_bag[1], tmp_path / "robot")[0]

    def channels(path: Path) -> dict[str, tuple[str, str, bytes]]:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        return {
            c.topic: (c.message_encoding, summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].data)
            for c in summary.channels.values()
        }

    assert channels(robot_out) == channels(cad_out)


def test_bare_mcap_of_a_ros2_bag_reads_the_same(tmp_path: Path) -> None:
    path = bag_path(tmp_path, "ros2")
    write_robot_bag(path, recording(30), "ros2")
    whole, _ = read_rosbag(path)
    (storage,) = path.glob("*.mcap")
    bare, _ = read_rosbag(storage)
    assert np.array_equal(whole.joint_positions, bare.joint_positions)
    assert np.array_equal(whole.stamps_ns, bare.stamps_ns)


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_writer_is_deterministic(tmp_path: Path, fmt: str) -> None:
    from stages.ingest.robot_bag_writer import Untidiness

    def write(name: str) -> bytes:
        path = bag_path(tmp_path / name, fmt)
        write_robot_bag(path, recording(30), fmt, Untidiness.every_kind(0.05), seed=7)
        return b"".join(p.read_bytes() for p in sorted([path] if path.is_file() else path.iterdir()))

    assert write("a") == write("b")


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_objects_from_tf_frames_named_in_the_profile(tmp_path: Path, fmt: str) -> None:
    path = bag_path(tmp_path, fmt)
    rec = recording(30)
    write_robot_bag(path, rec, fmt, layout=BagLayout(objects_as_tf=True))
    plain, _ = read_rosbag(path)
    assert plain.n_objects == 0  # by default objects come from /objects detections only
    profile = RosbagProfile(objects=ObjectsSection(tf_frame=r"^(?P<type>[a-z]+)_(?P<id>\d+)$"))
    session, report = read_rosbag(path, profile)
    assert (session.info.object_ids, session.info.object_types) == ((1, 2), ("cup", "bowl"))
    assert np.allclose(session.object_centroids, rec.object_centroids, rtol=0, atol=1e-12)
    assert np.isnan(session.object_extents).all()
    assert (session.object_flags == m.FLAG_CENTROID).all()
    assert report.objects == 2


def test_sqlite3_storage_and_a_bare_db3(tmp_path: Path) -> None:
    rec = recording(30)
    path = tmp_path / "sqlite_run"
    write_robot_bag(path, rec, "ros2", layout=BagLayout(ros2_storage="sqlite3"))
    (storage,) = path.glob("*.db3")
    for source in (path, storage):
        session, report = read_rosbag(source)
        assert np.allclose(session.joint_positions, rec.joint_positions, rtol=0, atol=1e-6)
        assert session.info.object_types == ("cup", "bowl") and session.ground_truth is not None
        assert report.messages_read == report.messages_claimed


def test_leading_slashes_of_old_tf_are_tolerated(tmp_path: Path) -> None:
    rec = recording(30)
    path = tmp_path / "hydro.bag"
    write_robot_bag(path, rec, "ros1", layout=BagLayout(frame_prefix="/"))
    assert "/head_1" in {child for _, child in tf_translations(path)}
    session, _ = read_rosbag(path)
    assert np.allclose(session.joint_positions, rec.joint_positions, rtol=0, atol=1e-6)
