"""The Rerun recording: verified by rerun's own CLI, and read back with rerun's chunk reader."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from export_data import detected, synthetic_session

from stages.export.rerun_replay import cad120_depth_frames, detected_entity, recording_id, write_rrd

RERUN = Path(sys.executable).with_name("rerun")


def rerun_cli() -> str:
    found = str(RERUN) if RERUN.is_file() else shutil.which("rerun")
    if found is None:
        pytest.skip("the rerun binary is not installed beside the interpreter nor on PATH")
    return found


def chunks(path: Path, entity: str) -> list:
    """The non-static chunks of `entity` as Arrow record batches."""
    from rerun.chunk import RrdReader

    stream = RrdReader(path).stream().filter(content=entity)
    return [c.to_record_batch() for c in stream.to_chunks() if c.entity_path == entity and not c.is_static]


def column(batches: list, name: str) -> list:
    return [v for b in batches for v in b.column(name).to_pylist()]


def entities(path: Path) -> set[str]:
    from rerun.chunk import RrdReader

    return {c.entity_path for c in RrdReader(path).stream().to_chunks()}


def latest_at(batches: list, component: str, frame: int):
    """The value of `component` in force at `frame` (the last row at or before it)."""
    rows = [(f, v) for f, v in zip(column(batches, "frame"), column(batches, component)) if f <= frame]
    return max(rows, key=lambda row: row[0])[1]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rrd")
    session = synthetic_session(n=70, k=2)
    detections = [detected(session, "full", "dp", seed=3)]
    notes = write_rrd(tmp / "r.rrd", session, detections)
    return session, detections, notes, tmp / "r.rrd"


def test_rerun_verifies_the_recording(recording) -> None:
    done = subprocess.run([rerun_cli(), "rrd", "verify", str(recording[3])], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]


def test_skeleton_has_one_row_per_frame(recording) -> None:
    session, _, _, path = recording
    batches = chunks(path, "/world/skeleton")
    assert sorted(column(batches, "frame")) == session.frames.tolist()
    rows = dict(zip(column(batches, "frame"), column(batches, "Points3D:keypoint_ids")))
    assert rows[1] == list(range(15))
    assert rows[int(session.frames[~session.tracked][0])] == []  # an untracked frame shows nothing


def test_labels_hold_the_detected_sub_activity_of_a_known_frame(recording) -> None:
    session, detections, _, path = recording
    frame = 50
    truth = next(s.sub_activity for s in detections[0].segments if s.start_frame <= frame <= s.end_frame)
    strip = chunks(path, "/" + detected_entity(detections[0]))
    assert latest_at(strip, "StateChange:state", frame) == [truth]
    current = dict(
        zip(
            column(chunks(path, "/labels/current"), "frame"),
            column(chunks(path, "/labels/current"), "TextDocument:text"),
        )
    )
    assert f"full/dp: {truth}" in current[frame][0]


def test_objects_are_boxes_where_the_centroid_is_known(recording) -> None:
    session, detections, _, path = recording
    rows = dict(
        zip(column(chunks(path, "/world/objects"), "frame"), column(chunks(path, "/world/objects"), "Boxes3D:labels"))
    )
    assert rows[1] == []  # no centroid in the first frames
    frame = 50
    seg = next(s for s in detections[0].segments if s.start_frame <= frame <= s.end_frame)
    assert rows[frame] == [f"bowl 1: {seg.affordances[0]}", f"box 2: {seg.affordances[1]}"]


def test_without_depth_and_detections_the_layers_are_absent_with_a_note(tmp_path: Path) -> None:
    session = synthetic_session(n=15, k=1)
    notes = write_rrd(tmp_path / "r.rrd", session, [])
    assert any("depth" in n for n in notes) and any("detected" in n for n in notes)
    found = entities(tmp_path / "r.rrd")
    assert "/world/camera/depth" not in found and not any(e.startswith("/labels/detected") for e in found)
    assert {"/world/skeleton", "/labels/ground_truth", "/notes"} <= found
    assert column(chunks(tmp_path / "r.rrd", "/notes"), "TextLog:text") == [[n] for n in notes]


def test_depth_pngs_become_the_depth_layer(tmp_path: Path) -> None:
    from PIL import Image

    session = synthetic_session(n=6, k=1)
    folder = tmp_path / "images"
    folder.mkdir()
    for frame in (2, 4):
        Image.fromarray(np.full((48, 64), 1000 * frame, np.uint16)).save(folder / f"Depth_{frame}.png")
    notes = write_rrd(tmp_path / "r.rrd", session, [], depth_frames=cad120_depth_frames(folder))
    assert not any("depth" in n for n in notes)
    assert sorted(column(chunks(tmp_path / "r.rrd", "/world/camera/depth"), "frame")) == [2, 4]
    assert cad120_depth_frames(tmp_path) is None  # a folder without Depth_*.png is no depth source


def test_recording_id_follows_the_session_id(recording) -> None:
    from rerun.chunk import RrdReader

    session, _, _, path = recording
    assert [r.recording_id for r in RrdReader(path).recordings()] == [recording_id(session.info.session_id)]
    assert recording_id("0510175411") != recording_id("0510175412")


def test_time_timeline_is_a_duration_or_a_wall_clock_timestamp(tmp_path: Path) -> None:
    session = synthetic_session(n=5, k=1)
    write_rrd(tmp_path / "cad.rrd", session, [])
    session.stamps_ns = session.stamps_ns + 1_700_000_000_000_000_000  # a robot log's own clock
    write_rrd(tmp_path / "robot.rrd", session, [])
    kinds = [
        str(chunks(tmp_path / name, "/world/skeleton")[0].schema.field("time").type)
        for name in ("cad.rrd", "robot.rrd")
    ]
    assert kinds == ["duration[ns]", "timestamp[ns]"]


def test_the_camera_projects_the_skeleton_as_cad120_does(recording) -> None:
    from rerun.chunk import RrdReader

    from stages.geometry import canonical_to_openni_mm, openni_mm_to_pixel

    session, _, _, path = recording
    (camera,) = [
        c.to_record_batch() for c in RrdReader(path).stream().filter(content="/world/camera").to_chunks() if c.is_static
    ]
    world_from_camera = np.array(camera.column("Transform3D:mat3x3").to_pylist()[0][0]).reshape(3, 3).T  # column-major
    image_from_camera = np.array(camera.column("Pinhole:image_from_camera").to_pylist()[0][0]).reshape(3, 3).T
    head = session.joint_positions[0, 0]
    uvw = image_from_camera @ (world_from_camera.T @ head)
    assert np.allclose(uvw[:2] / uvw[2], openni_mm_to_pixel(canonical_to_openni_mm(head)), atol=1e-3)


def test_the_default_blueprint_lays_out_3d_image_labels_and_timeline(recording) -> None:
    from rerun.chunk import RrdReader

    reader = RrdReader(recording[3])
    (blueprint,) = reader.blueprints()
    views = {}
    for chunk in reader.stream(store=blueprint).to_chunks():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            views[batch.column("ViewBlueprint:class_identifier").to_pylist()[0][0]] = batch.column(
                "ViewBlueprint:space_origin"
            ).to_pylist()[0][0]
    assert views == {
        "3D": "world",
        "2D": "world/camera",
        "TextDocument": "labels/current",
        "TextLog": "/",
        "StateTimeline": "labels",
    }
