"""stages.resample: a session brought to the nominal rate by frame selection, losses kept lost,
ground-truth segments renumbered consistently, features meaning the same at 30 Hz as at 14 Hz."""

from __future__ import annotations

import numpy as np
import pytest
from robot_sessions import START_NS, session_at

from schemas.messages import FLAG_LOST
from stages.features.segment import raw_features
from stages.frames import frames_table, object_frames_table
from stages.resample import resample_session, segments_over
from stages.session import SegmentLabel, Session


def test_a_session_at_the_rate_is_returned_as_it_is() -> None:
    session = session_at(14.0)
    assert resample_session(session, 14.0) is session


def test_thirty_hz_comes_out_on_the_fourteen_hz_grid_with_observed_values() -> None:
    source = session_at(30.0)
    out = resample_session(source, 14.0)
    assert out.info.rate_hz == 14.0 and out.n_frames == 6 * 14 + 1
    np.testing.assert_array_equal(out.frames, np.arange(1, out.n_frames + 1))
    np.testing.assert_array_equal(
        out.stamps_ns - START_NS, np.rint(np.arange(out.n_frames) * 1e9 / 14).astype(np.int64)
    )
    chosen = out.extra["source_frames"] - 1
    # the latest source frame at or before each grid time (a quarter period of jitter allowed)
    age = out.stamps_ns - source.stamps_ns[chosen]
    assert (age > -1e9 / 30 / 4).all() and (age < 1e9 / 30).all()
    np.testing.assert_array_equal(out.joint_positions, source.joint_positions[chosen])
    np.testing.assert_array_equal(out.object_centroids, source.object_centroids[chosen])
    time_s = frames_table(out).column("time_s").to_numpy()
    np.testing.assert_allclose(time_s, (out.frames - 1) / 14.0, atol=1e-9)
    assert object_frames_table(out).num_rows == out.n_frames


def test_ground_truth_segments_follow_their_source_frames() -> None:
    source = session_at(30.0)
    out = resample_session(source, 14.0)
    segs = out.ground_truth.segments
    assert [s.sub_activity for s in segs] == [s.sub_activity for s in source.ground_truth.segments]
    assert segs[0].start_frame == 1 and segs[-1].end_frame == out.n_frames
    assert all(b.start_frame == a.end_frame + 1 for a, b in zip(segs, segs[1:]))
    source_label = np.empty(source.n_frames + 1, dtype=object)
    for s in source.ground_truth.segments:
        source_label[s.start_frame : s.end_frame + 1] = s.sub_activity
    for s in segs:  # each output frame is labelled as the source frame it was taken from
        assert set(source_label[out.extra["source_frames"][s.start_frame - 1 : s.end_frame]]) == {s.sub_activity}
    # and a cut at 2.5 s stays at 2.5 s
    assert abs((segs[2].start_frame - 1) / 14.0 - 2.5) <= 1 / 14


def test_tracker_losses_stay_lost_and_holes_in_time_become_lost_frames() -> None:
    source = session_at(30.0)
    lost = slice(60, 75)  # filled by a reader: untracked frames, NaN values
    source.tracked[lost] = False
    source.joint_positions[lost] = np.nan
    source.joint_confidence[lost] = 0.0
    source.object_centroids[lost] = np.nan
    source.object_flags[lost] = FLAG_LOST
    out = resample_session(source, 14.0)
    from_lost = ~source.tracked[out.extra["source_frames"] - 1]
    assert from_lost.sum() >= 6
    np.testing.assert_array_equal(~out.tracked, from_lost)
    assert np.isnan(out.joint_positions[from_lost]).all() and not np.isnan(out.joint_positions[~from_lost]).any()

    keep = np.r_[0:100, 130 : source.n_frames]  # a hole of 1 s with no frames at all
    holed = Session(
        info=source.info,
        frames=source.frames[keep],
        stamps_ns=source.stamps_ns[keep],
        ground_truth=None,
        **session_at(30.0).frame_arrays(keep),
    )
    out = resample_session(holed, 14.0)
    grid_s = (out.stamps_ns - START_NS) / 1e9
    inside = (grid_s > 99 / 30 + 1.5 / 30) & (grid_s < 130 / 30 - 0.25 / 30)
    assert inside.sum() >= 12
    np.testing.assert_array_equal(~out.tracked, inside)
    assert np.isnan(out.joint_positions[inside]).all() and (out.joint_confidence[inside] == 0).all()
    assert (out.object_flags[inside] == FLAG_LOST).all()
    assert "marked lost" in out.info.notes[-1]


def test_a_segment_shorter_than_an_output_frame_is_dropped() -> None:
    segments = (SegmentLabel(1, 4, "reaching", ()), SegmentLabel(5, 5, "moving", ()), SegmentLabel(6, 9, "placing", ()))
    source_frames = np.array([1, 3, 6, 8])  # frame 5 is never chosen
    out = segments_over(segments, source_frames)
    assert [(s.start_frame, s.end_frame, s.sub_activity) for s in out] == [(1, 2, "reaching"), (3, 4, "placing")]


@pytest.mark.parametrize("kind", ["skeleton", "temporal_skeleton", "temporal_object", "object"])
def test_features_of_a_30_hz_log_match_the_14_hz_recording_of_the_same_motion(kind: str) -> None:
    """The point of resampling: per-frame temporal features and strided path lengths mean the
    same. Without it, the 30 Hz log's per-frame speeds come out at 14/30 of CAD-120's."""

    def features(session: Session) -> np.ndarray:
        segs = [(s.start_frame, s.end_frame) for s in session.ground_truth.segments]
        table = raw_features(session, segs, stride=5).tables()[kind]
        return np.column_stack(
            [table.column(c).to_numpy() for c in table.column_names if table.schema.field(c).type == "double"]
        )

    at_14 = features(session_at(14.0))
    resampled = features(resample_session(session_at(30.0), 14.0))
    raw_30 = features(session_at(30.0))
    assert at_14.shape == resampled.shape
    scale = np.abs(at_14).max(axis=0) + 1e-6
    assert np.nanmax(np.abs(resampled - at_14) / scale) < 0.05  # measured: 1-2 %
    if kind.startswith("temporal"):
        assert np.nanmax(np.abs(raw_30 - at_14) / scale) > 0.3  # what resampling is for (measured: 53 %)


def test_the_frames_step_writes_a_14_hz_session_byte_identical_to_the_unresampled_tables(tmp_path) -> None:
    from pipeline.engine.step import StepContext
    from pipeline.steps import frames
    from stages.frames import write_partition_file
    from stages.session_mcap import read_session_mcap, write_session_mcap

    (tmp_path / "in").mkdir()
    write_session_mcap(tmp_path / "in" / "session.mcap", session_at(14.0))
    frames.run(StepContext("frames", "s", dict(frames.STEP.params), {"session": tmp_path / "in"}, tmp_path / "out"))
    direct = read_session_mcap(tmp_path / "in" / "session.mcap")
    write_partition_file(frames_table(direct), tmp_path / "direct" / "frames.parquet")
    write_partition_file(object_frames_table(direct), tmp_path / "direct" / "object_frames.parquet")
    for name in ("frames.parquet", "object_frames.parquet"):
        assert (tmp_path / "out" / name).read_bytes() == (tmp_path / "direct" / name).read_bytes()
