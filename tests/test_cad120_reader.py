"""The CAD-120 reader on valid input: values, conventions, layout variants, the convert command."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from cad120_files import N_FRAMES, SEGMENTS, VIDEO_ID, write_video

from pipeline.cli import main
from schemas import messages as m
from stages.fileio import sha256_files
from stages.geometry import openni_mm_to_canonical
from stages.ingest.cad120 import SIMULATED_MARKER, find_videos, read_video, source_files
from stages.session_mcap import read_session_mcap


def test_values_and_conventions(tmp_path: Path) -> None:
    written = write_video(tmp_path)
    (ref,) = find_videos(tmp_path)
    session, warnings = read_video(ref, rate_hz=10.0)
    info = session.info
    assert (info.session_id, info.subject, info.activity) == (VIDEO_ID, "Subject1", "making_cereal")
    assert (info.object_ids, info.object_types) == ((1, 2), ("bowl", "box"))
    assert (info.source, info.simulated, info.has_depth) == ("cad120", False, False)
    assert np.array_equal(session.frames, np.arange(1, N_FRAMES + 1))
    assert np.array_equal(session.stamps_ns, np.arange(N_FRAMES) * 100_000_000)
    assert np.allclose(session.joint_positions, openni_mm_to_canonical(written.joints_mm), rtol=0, atol=1e-12)
    assert np.array_equal(session.joint_orientations[:, :, [0, 4, 8]], np.ones((N_FRAMES, 11, 3)))
    assert np.array_equal(session.object_boxes, written.boxes)
    assert np.array_equal(session.object_transforms[0, 0], [1, 0, 0, 0, 1, 0])
    assert np.isnan(session.object_centroids).all()
    assert (session.object_flags == m.FLAG_BOX_VALID).all()
    assert [(s.start_frame, s.end_frame, s.sub_activity, s.affordances) for s in session.ground_truth.segments] == list(
        SEGMENTS
    )
    assert any("no depth images" in w for w in warnings)
    assert session.extra["problems"] == []


def test_layout_variants_are_accepted(tmp_path: Path) -> None:
    """Extra top folder, full activity token, no trailing commas, END in activityLabel.txt,
    labels starting after frame 1, two subjects: all read, sorted by subject."""
    top = tmp_path / "CAD120"
    write_video(
        top,
        subject=4,
        activity_folder="having_meal",
        activity_token="having_meal",
        object_types=("cup", "plate"),
        object_trailing_comma=False,
    )
    written = write_video(top, subject=1, video_id="0126141638")
    with open(written.activity_label, "a") as f:
        f.write("END\n")
    written.labeling.write_text(written.labeling.read_text().replace("0126141638,1,10,", "0126141638,5,10,"))
    refs = find_videos(tmp_path)
    assert [(r.subject, r.activity_folder, r.video_id) for r in refs] == [
        (1, "making_cereal", "0126141638"),
        (4, "having_meal", VIDEO_ID),
    ]
    first, _ = read_video(refs[0])
    assert first.ground_truth.segments[0].start_frame == 5
    second, _ = read_video(refs[1])
    assert (second.info.subject, second.info.activity, second.info.object_types) == (
        "Subject4",
        "having_meal",
        ("cup", "plate"),
    )
    assert np.isfinite(second.object_boxes).all()


def test_object_files_of_different_conventions(tmp_path: Path) -> None:
    """Object files are parsed together when they share a layout; one without trailing commas
    beside one with them is read file by file, to the same values."""
    written = write_video(tmp_path)
    written.objects[1].write_text(written.objects[1].read_text().replace(",\n", "\n"))
    session, _ = read_video(find_videos(tmp_path)[0])
    assert np.array_equal(session.object_boxes, written.boxes)
    assert session.extra["problems"] == []


def test_simulated_marker_sets_source(tmp_path: Path) -> None:
    write_video(tmp_path)
    (tmp_path / SIMULATED_MARKER).write_text("written by atcrf simulate\n")
    session, _ = read_video(find_videos(tmp_path)[0])
    assert (session.info.source, session.info.simulated) == ("simulated-cad120", True)


def test_source_files_and_digest(tmp_path: Path) -> None:
    written = write_video(tmp_path, depth=True)
    (ref,) = find_videos(tmp_path)
    files = source_files(ref)
    assert files[:5] == [written.activity_label, written.labeling, written.skeleton, *written.objects]
    assert len(files) == 5 + N_FRAMES
    before, _ = read_video(ref)
    assert before.info.source_digest == sha256_files(files)  # the files parsed are hashed from memory: the same digest
    written.objects[1].write_text(written.objects[1].read_text().replace("1,0,0,0,1,0", "1,0,0,0,1,0.5", 1))
    after, _ = read_video(ref)
    assert before.info.source_digest != after.info.source_digest


def test_convert_command_writes_the_layout(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_video(tmp_path / "in")
    write_video(
        tmp_path / "in",
        subject=3,
        activity_folder="taking_medicine",
        activity_token="taking_medicine",
        object_types=("medcinebox", "cup"),
        video_id="1130144242",
    )
    assert main(["convert", "cad120", str(tmp_path / "in"), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr()
    assert out.err == ""
    assert out.out.startswith("converted 2 of 2 videos (60 frames)")
    written = sorted(p.relative_to(tmp_path / "out").as_posix() for p in (tmp_path / "out").rglob("*") if p.is_file())
    assert written == ["Subject1/making_cereal/0510175411.mcap", "Subject3/taking_medicine/1130144242.mcap"]
    session = read_session_mcap(tmp_path / "out" / written[1])
    assert (session.info.session_id, session.info.subject, session.n_frames) == ("1130144242", "Subject3", N_FRAMES)


def test_parallel_conversion_gives_the_same_bytes(tmp_path: Path) -> None:
    for video_id in ("0510175411", "0510175412", "0510175413"):
        write_video(tmp_path / "in", video_id=video_id)
    digests = []
    for jobs in ("1", "2"):
        out = tmp_path / f"out{jobs}"
        assert main(["convert", "cad120", str(tmp_path / "in"), "--out", str(out), "--jobs", jobs]) == 0
        digests.append({p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out.rglob("*.mcap"))})
    assert len(digests[0]) == 3 and digests[0] == digests[1]


def test_windows_line_ends_and_spaces_read_the_same(tmp_path: Path) -> None:
    written = write_video(tmp_path)
    (ref,) = find_videos(tmp_path)
    expected, _ = read_video(ref)
    text = written.skeleton.read_text()
    written.skeleton.write_text(text.replace(",\n", "\r\n").replace(",", ", "))
    session, _ = read_video(ref)
    assert np.array_equal(session.joint_positions, expected.joint_positions)
    assert np.array_equal(session.joint_orientations, expected.joint_orientations)


def test_archives_unpacked_apart_are_found(tmp_path: Path) -> None:
    """Annotations and depth images each under their own top folder."""
    write_video(tmp_path / "annotations", depth=True)
    (tmp_path / "images").mkdir()
    (tmp_path / "annotations" / "Subject1_rgbd_images").rename(tmp_path / "images" / "Subject1_rgbd_images")
    (ref,) = find_videos(tmp_path)
    assert ref.depth_dir == tmp_path / "images" / "Subject1_rgbd_images" / "making_cereal" / VIDEO_ID
    assert read_video(ref)[0].info.has_depth


def test_lost_and_partial_boxes_are_kept_and_flagged(tmp_path: Path) -> None:
    written = write_video(tmp_path, depth=True)
    lines = written.objects[0].read_text().splitlines()
    for number, box in ((5, "0,0,0,0"), (6, "700,100,760,150"), (7, "600,100,660,150")):
        fields = lines[number - 1].split(",")
        lines[number - 1] = ",".join(fields[:2] + box.split(",") + fields[6:])
    written.objects[0].write_text("\n".join(lines) + "\n")
    session, _ = read_video(find_videos(tmp_path)[0])
    flags = session.object_flags[4:7, 0]
    assert list(flags & (m.FLAG_BOX_VALID | m.FLAG_LOST)) == [m.FLAG_LOST, m.FLAG_LOST, 0]
    assert np.array_equal(session.object_boxes[4, 0], [0, 0, 0, 0])
    assert np.isnan(session.object_centroids[4:6, 0]).all()
