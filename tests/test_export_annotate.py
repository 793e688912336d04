"""The annotated MCAP: readable as ROS 2, session topics unchanged, detections and visuals right."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from export_data import detected, synthetic_session

from schemas.vocab import AFFORDANCE_INDEX, JOINTS
from stages.export.annotate import (
    JOINT_FRAMES,
    TOPIC_MARKERS,
    TOPIC_TF,
    read_detected_labelings,
    write_annotated_mcap,
)
from stages.export.palette import AFFORDANCE_RGBA
from stages.session_mcap import write_session_mcap


def raw_messages(path: Path, topic: str) -> list[tuple[int, bytes]]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(msg.log_time, bytes(msg.data)) for _, _, msg in make_reader(f).iter_messages(topics=[topic])]


def decoded(path: Path) -> dict[str, list]:
    """Every message of `path` decoded by rosbags' AnyReader, by topic."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list] = {}
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


@pytest.fixture(scope="module")
def annotated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("annotated")
    session = synthetic_session(n=80, k=2)
    detections = [detected(session, "full", "dp", seed=1), detected(session, "full", "heuristic", seed=2)]
    counts = write_annotated_mcap(tmp / "a.mcap", session, detections)
    write_session_mcap(tmp / "s.mcap", session)
    return session, detections, counts, tmp / "a.mcap", tmp / "s.mcap", decoded(tmp / "a.mcap")


def test_every_message_decodes_with_rosbags(annotated) -> None:
    session, _, counts, _, _, msgs = annotated
    assert {t: len(v) for t, v in msgs.items()} == counts
    assert counts["/markers"] == session.n_frames == counts["/skeleton"]
    assert counts[TOPIC_TF] == int(session.tracked.sum())  # untracked frames have no /tf


def test_session_topics_are_those_of_the_session_mcap(annotated) -> None:
    _, _, _, path, session_path, _ = annotated
    for topic in ("/session", "/labels/ground_truth", "/skeleton", "/objects"):
        assert raw_messages(path, topic) == raw_messages(session_path, topic), topic


def test_detected_labels_are_the_detections_given(annotated) -> None:
    session, detections, _, path, _, msgs = annotated
    assert read_detected_labelings(path) == detections
    assert [(x.method, x.segmentation) for x in msgs["/labels/detected"]] == [("full", "dp"), ("full", "heuristic")]
    assert read_detected_labelings(annotated[4]) == []  # a session MCAP has none


def test_tf_has_one_frame_per_known_joint(annotated) -> None:
    session, _, _, _, _, msgs = annotated
    first = msgs[TOPIC_TF][0]
    assert [t.child_frame_id for t in first.transforms] == list(JOINT_FRAMES)
    hand = first.transforms[JOINTS.index("RIGHT_HAND")].transform
    assert np.allclose([hand.translation.x, hand.translation.y, hand.translation.z], session.joint_positions[0, 12])
    assert (hand.rotation.x, hand.rotation.y, hand.rotation.z, hand.rotation.w) == (0.0, 0.0, 0.0, 1.0)
    assert all(t.header.frame_id == "kinect" for t in first.transforms)


def test_markers_show_bones_affordance_colours_and_labels(annotated) -> None:
    session, detections, _, _, _, msgs = annotated
    i = 40  # a tracked frame with known centroids
    frame = int(session.frames[i])
    markers = {(mk.ns, mk.id): mk for mk in msgs[TOPIC_MARKERS][i].markers}
    bones = markers[("skeleton", 0)]
    assert bones.type == bones.LINE_LIST and len(bones.points) == 28
    seg = next(s for s in detections[0].segments if s.start_frame <= frame <= s.end_frame)
    cube = markers[("objects", 1)]
    assert cube.type == cube.CUBE and cube.action == cube.ADD
    expected = AFFORDANCE_RGBA[AFFORDANCE_INDEX[seg.affordances[0]]] / 255.0
    assert np.allclose([cube.color.r, cube.color.g, cube.color.b, cube.color.a], expected, atol=1e-6)
    assert np.allclose(
        [cube.pose.position.x, cube.pose.position.y, cube.pose.position.z], session.object_centroids[i, 0]
    )
    gt = next(s for s in session.ground_truth.segments if s.start_frame <= frame <= s.end_frame)
    text = markers[("labels", 0)]
    assert text.type == text.TEXT_VIEW_FACING
    assert text.text.splitlines()[:2] == [f"ground_truth: {gt.sub_activity}", f"full/dp: {seg.sub_activity}"]


def test_unknown_things_are_deleted_not_left_stale(annotated) -> None:
    session, _, _, _, _, msgs = annotated
    first = {(mk.ns, mk.id): mk for mk in msgs[TOPIC_MARKERS][0].markers}
    assert first[("objects", 1)].action == first[("objects", 1)].DELETE  # no centroid in the first frames
    untracked = int(np.flatnonzero(~session.tracked)[0])
    bones = {(mk.ns, mk.id): mk for mk in msgs[TOPIC_MARKERS][untracked].markers}[("skeleton", 0)]
    assert bones.action == bones.DELETE
    assert first[("labels", 0)].text.startswith("ground_truth: -")  # ground truth starts at frame 3


def test_same_input_same_bytes_and_no_detections(tmp_path: Path) -> None:
    session = synthetic_session(n=20, k=1)
    for name in ("a.mcap", "b.mcap"):
        write_annotated_mcap(tmp_path / name, session, [])
    digests = {hashlib.sha256((tmp_path / n).read_bytes()).hexdigest() for n in ("a.mcap", "b.mcap")}
    assert len(digests) == 1
    assert "/labels/detected" not in decoded(tmp_path / "a.mcap")


def test_detections_that_do_not_fit_leave_nothing(tmp_path: Path) -> None:
    session = synthetic_session(n=20, k=2)
    other = detected(synthetic_session(n=20, k=1))
    with pytest.raises(ValueError, match="objects"):
        write_annotated_mcap(tmp_path / "a.mcap", session, [other])
    with pytest.raises(ValueError, match="repeat"):
        write_annotated_mcap(tmp_path / "a.mcap", session, [detected(session), detected(session)])
    assert list(tmp_path.iterdir()) == []


def test_rerun_checks_it_and_maps_tf_to_transforms(annotated, tmp_path: Path) -> None:
    rerun = Path(sys.executable).with_name("rerun")
    if not rerun.is_file():
        pytest.skip("the rerun binary is not installed beside the interpreter")
    session, _, _, path, _, _ = annotated
    check = subprocess.run([str(rerun), "mcap", "check", str(path)], capture_output=True, text=True, timeout=60)
    assert check.returncode == 0, check.stderr[-2000:]
    out = tmp_path / "converted.rrd"
    subprocess.run(
        [str(rerun), "mcap", "convert", str(path), "-o", str(out)], capture_output=True, timeout=60, check=True
    )
    from rerun.chunk import RrdReader

    tf_rows = sum(c.num_rows for c in RrdReader(out).stream().filter(content="/tf").to_chunks() if not c.is_static)
    assert tf_rows == 15 * int(session.tracked.sum())  # one Transform3D per joint and tracked frame


def test_chunked_zstd_indexed(annotated) -> None:
    from mcap.reader import make_reader

    with open(annotated[3], "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert summary.statistics.message_count == sum(annotated[2].values())


def test_a_failure_while_writing_leaves_nothing(tmp_path: Path, monkeypatch) -> None:
    from stages.export import annotate

    def broken(self, i, hdr):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(annotate.VisualMessages, "markers", broken)
    with pytest.raises(RuntimeError):
        write_annotated_mcap(tmp_path / "a.mcap", synthetic_session(n=5, k=1), [])
    assert list(tmp_path.iterdir()) == []
