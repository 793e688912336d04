"""Bad CAD-120 input: one line naming the file and line, exit 1, the other video still converted,
nothing half-written, no traceback."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from cad120_files import VIDEO_ID, WrittenVideo, write_video

from pipeline.cli import main
from stages.session_mcap import read_session_mcap

GOOD_ID = "0510175499"


def _edit_line(path: Path, number: int, edit: Callable[[str], str]) -> None:
    lines = path.read_text().splitlines()
    lines[number - 1] = edit(lines[number - 1])
    path.write_text("\n".join(lines) + "\n")


def _drop_lines(path: Path, numbers: set[int]) -> None:
    lines = path.read_text().splitlines()
    path.write_text("\n".join(line for i, line in enumerate(lines, start=1) if i not in numbers) + "\n")


def short_skeleton_line(v: WrittenVideo) -> tuple[Path, str]:
    _edit_line(v.skeleton, 5, lambda line: line.rsplit(",", 2)[0] + ",")
    return v.skeleton, ":5: 170 values"


def non_numeric_field(v: WrittenVideo) -> tuple[Path, str]:
    _edit_line(v.skeleton, 7, lambda line: line.replace(",1,", ",x1,", 1))
    return v.skeleton, ":7: value 2 is 'x1', not a number"


def frame_gap(v: WrittenVideo) -> tuple[Path, str]:
    _drop_lines(v.skeleton, {12})
    return v.skeleton, ":12: frame 13 follows frame 11"


def short_object_file(v: WrittenVideo) -> tuple[Path, str]:
    _drop_lines(v.objects[1], set(range(26, 31)))
    return v.objects[1], ":26: object file ends after 25 frames, the skeleton has 30"


def unknown_sub_activity(v: WrittenVideo) -> tuple[Path, str]:
    v.labeling.write_text(v.labeling.read_text().replace(f"{VIDEO_ID},11,20,moving", f"{VIDEO_ID},11,20,juggling"))
    return v.labeling, ":5: unknown sub-activity 'juggling'"


def unknown_affordance(v: WrittenVideo) -> tuple[Path, str]:
    v.labeling.write_text(
        v.labeling.read_text().replace(f"{VIDEO_ID},11,20,moving,movable", f"{VIDEO_ID},11,20,moving,throwable")
    )
    return v.labeling, ":5: unknown affordance 'throwable'"


def missing_activity_label(v: WrittenVideo) -> tuple[Path, str]:
    v.activity_label.write_text(
        "".join(line for line in v.activity_label.read_text().splitlines(True) if not line.startswith(VIDEO_ID))
    )
    return v.activity_label, f": no line for video {VIDEO_ID}"


def empty_object_file(v: WrittenVideo) -> tuple[Path, str]:
    v.objects[0].write_text("")
    return v.objects[0], ":1: empty file"


@pytest.mark.parametrize(
    "corrupt",
    [
        short_skeleton_line,
        non_numeric_field,
        frame_gap,
        short_object_file,
        unknown_sub_activity,
        unknown_affordance,
        missing_activity_label,
        empty_object_file,
    ],
)
def test_bad_video_is_reported_and_the_other_converted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], corrupt
) -> None:
    write_video(tmp_path / "in", video_id=GOOD_ID)
    bad_file, message = corrupt(write_video(tmp_path / "in"))
    out = tmp_path / "out"
    assert main(["convert", "cad120", str(tmp_path / "in"), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err
    assert captured.err.startswith(f"{bad_file}{message}")
    assert captured.out.startswith("converted 1 of 2 videos (30 frames)")
    assert [p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()] == [
        f"Subject1/making_cereal/{GOOD_ID}.mcap"
    ]


def test_truncated_file_converts_up_to_the_cut(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A file cut inside a line (a recorder that died) is read as far as valid: the cut line is
    dropped, the loss said on stderr and kept in the session; --strict refuses it instead."""
    video = write_video(tmp_path / "in")
    text = video.skeleton.read_text()
    cut = text.index("\n20,") + 40
    video.skeleton.write_text(text[:cut])  # cut inside the line of frame 20
    assert main(["convert", "cad120", str(tmp_path / "in"), "--out", str(tmp_path / "out")]) == 0
    captured = capsys.readouterr()
    line = (
        f"{video.skeleton}: recovered from damage (line 20 is cut and no END follows): read 19 messages, "
        f"dropped 1 messages ({cut - text.index(chr(10) + '20,') - 1} bytes), lost an unknown time at the end"
    )
    assert captured.err == line + "\n"
    out = tmp_path / "out" / "Subject1" / "making_cereal" / f"{VIDEO_ID}.mcap"
    session = read_session_mcap(out)
    assert session.n_frames == 19 and session.ground_truth.segments[-1].end_frame == 19
    assert session.info.recovered and session.info.dropped_messages == 1 and session.info.lost_seconds is None
    assert line in session.info.notes
    out.unlink()
    assert main(["convert", "cad120", str(tmp_path / "in"), "--out", str(tmp_path / "out"), "--strict"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{video.skeleton}: damaged: line 20 is cut and no END follows") and "--strict" in err
    assert not out.exists()


def test_stale_output_of_a_now_invalid_video_is_removed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    video = write_video(tmp_path / "in")
    assert main(["convert", "cad120", str(tmp_path / "in"), "--out", str(tmp_path / "out")]) == 0
    frame_gap(video)
    assert main(["convert", "cad120", str(tmp_path / "in"), "--out", str(tmp_path / "out")]) == 1
    assert not list((tmp_path / "out").rglob("*.mcap"))


def test_root_without_annotations_is_a_usage_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "Subject1_rgbd_images").mkdir()
    assert main(["convert", "cad120", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Subject<N>_annotations" in err and str(tmp_path) in err
