"""The observed past at t: from positions 0..t only, ground-truth segments up to t (the current
one cut at t), the heuristic segmentation of the prefix, the CRF's labels of the segments."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stages.anticipation.observe import observe, truncate_session
from stages.crf.graph import allowed_from_types
from stages.crf.inference import predict
from stages.detection.examples import session_graph
from stages.features.segment import raw_features
from tests.anticipation_data import TEST, fold_models, simulated_session


@pytest.fixture(scope="module")
def session():
    return simulated_session(*TEST[0])


def test_truncation_keeps_the_segments_begun_and_cuts_the_current_one(session) -> None:
    segments = session.ground_truth.segments
    t = int(np.searchsorted(session.frames, segments[2].start_frame)) + 5
    cut = truncate_session(session, t + 1)
    assert cut.n_frames == t + 1 and cut.joint_positions.shape[0] == t + 1
    kept = cut.ground_truth.segments
    assert [s.start_frame for s in kept] == [s.start_frame for s in segments[:3]]
    assert kept[2].end_frame == session.frames[t] < segments[2].end_frame
    assert kept[:2] == segments[:2]
    with pytest.raises(ValueError, match="cannot observe"):
        truncate_session(session, session.n_frames + 1)


def test_ground_truth_past(session) -> None:
    detection, model = fold_models()
    segments = session.ground_truth.segments
    t = int(np.searchsorted(session.frames, segments[3].start_frame)) + 9
    past = observe(session, t, "ground_truth", detection, model.stride)
    assert past.n_segments == 4 and past.ends[-1] == t and past.elapsed == 10
    assert past.starts.tolist() == [int(np.searchsorted(session.frames, s.start_frame)) for s in segments[:4]]
    # the features and labels of a session that really ended at t, its last segment cut at t
    cut = truncate_session(session, t + 1)
    features = raw_features(cut, stride=model.stride)
    assert np.array_equal(features.array("skeleton"), past.features.array("skeleton"))
    graph = session_graph(features, detection.thresholds, additive=False)
    found = predict(graph, detection.weights["full"], allowed_from_types(graph))
    assert np.array_equal(found.labels.sub_activity, past.labels.sub_activity)
    assert past.contact.shape == (4, session.n_objects)


def test_heuristic_past_covers_the_prefix(session) -> None:
    detection, model = fold_models()
    past = observe(session, 300, "heuristic", detection, model.stride)
    assert past.starts[0] == 0 and past.ends[-1] == 300
    assert np.array_equal(past.starts[1:], past.ends[:-1] + 1) and past.n_segments > 3
    assert (np.diff(past.starts) <= 50).all()


def test_no_ground_truth_segment_yet_is_an_error() -> None:
    detection, model = fold_models()
    session = simulated_session(*TEST[0])
    late = replace(session, ground_truth=replace(session.ground_truth, segments=session.ground_truth.segments[1:]))
    with pytest.raises(ValueError, match="no ground-truth segment has started"):
        observe(late, 0, "ground_truth", detection, model.stride)
    with pytest.raises(ValueError, match="segmentation must be one of"):
        observe(late, 30, "dp", detection, model.stride)
