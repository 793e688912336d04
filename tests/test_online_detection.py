"""Online detection of the past (Table 3): the online discipline (labels at a point do not depend
on later frames), the joint labelling's reduction to the CRF without futures, and the scored rows."""

from __future__ import annotations

import numpy as np
import pytest

from stages.anticipation.observe import observe
from stages.anticipation.online import anticipation_points
from stages.anticipation.online_detection import (
    FUTURES,
    RECENT_SEGMENTS,
    NextSegmentFutures,
    joint_labels,
    scored_rows,
    segment_labels,
)
from tests.anticipation_data import TEST, fold_models, fold_motion, simulated_session
from tests.test_anticipation_online import changed_after


@pytest.fixture(scope="module")
def models():
    return fold_models()


@pytest.fixture(scope="module")
def session():
    return simulated_session(*TEST[0])


def rows_up_to(session, labels, points, f):
    rows = scored_rows(session, labels, [t for t in points if t <= f])
    return list(zip(*rows.values()))


@pytest.mark.parametrize(
    "methods", [("full", "atcrf_discrete"), pytest.param(("atcrf",), marks=pytest.mark.slow)], ids=["", "atcrf"]
)
def test_labels_at_a_point_do_not_change_when_later_frames_change(models, session, methods) -> None:
    detection, model = models
    points = anticipation_points(session)
    f = points[len(points) // 2]
    before = segment_labels(session, detection, model, methods, motion=fold_motion())
    after = segment_labels(changed_after(session, f), detection, model, methods, motion=fold_motion())
    assert rows_up_to(session, before, points, f) == rows_up_to(session, after, points, f)
    # the test can fail: the whole session's later labels do follow the changed frames
    assert scored_rows(session, before, points) != scored_rows(session, after, points)


def test_without_futures_the_joint_labels_are_the_crf_ones(models, session) -> None:
    detection, model = models
    t = int(np.searchsorted(session.frames, session.ground_truth.segments[2].end_frame))
    past = observe(session, t, "ground_truth", detection, model.stride, model.contact_m)
    none = NextSegmentFutures(np.zeros(0), np.zeros((0, 10)), np.zeros((0, past.n_objects, 12)))
    labels = joint_labels(past, detection, none)
    assert np.array_equal(labels.sub_activity, past.labels.sub_activity)
    assert np.array_equal(labels.affordance, past.labels.affordance)
    # one certain future whose temporal edge strongly prefers another label moves the ended segment
    other = (int(past.labels.sub_activity[-1]) + 1) % 10
    pull = np.zeros((1, 10))
    pull[0, other] = 1e3
    pushed = joint_labels(past, detection, NextSegmentFutures(np.ones(1), pull, np.zeros((1, past.n_objects, 12))))
    assert pushed.sub_activity[-1] == other


def test_rows_score_the_three_most_recent_ended_segments(models, session) -> None:
    detection, model = models
    points = anticipation_points(session)
    labels = segment_labels(session, detection, model, ("full", "atcrf_discrete"))
    rows = scored_rows(session, labels, points)
    ends = np.searchsorted(session.frames, [s.end_frame for s in session.ground_truth.segments])
    for method in ("full", "atcrf_discrete"):
        at = [i for i, m in enumerate(rows["method"]) if m == method and rows["target"][i] == "sub_activity"]
        t = points[-1]
        last = [rows["segment"][i] for i in at if rows["observed_until_frame"][i] == t]
        assert last == [int(i) for i in np.flatnonzero(ends < t)][-RECENT_SEGMENTS:]
        k = session.n_objects
        assert rows["target"].count("affordance") == k * rows["target"].count("sub_activity")


def test_the_particle_futures_of_the_next_segment(models, session) -> None:
    detection, model = models
    t = int(np.searchsorted(session.frames, session.ground_truth.segments[2].end_frame))
    past = observe(session, t, "ground_truth", detection, model.stride, model.contact_m)
    built = [FUTURES["atcrf"](past, model, detection, np.random.default_rng(4), fold_motion()) for _ in range(2)]
    futures = built[0]
    assert futures.weights.sum() == pytest.approx(1.0) and (futures.weights > 0).all()
    assert futures.temporal_sub.shape == (len(futures.weights), 10)
    assert futures.temporal_aff.shape == (len(futures.weights), past.n_objects, 12)
    # seeded: the same draw gives the same futures; and they are what joint_labels reads
    assert all(np.array_equal(getattr(futures, f), getattr(built[1], f)) for f in ("weights", "temporal_sub"))
    assert joint_labels(past, detection, futures).sub_activity.shape == past.labels.sub_activity.shape
    with pytest.raises(ValueError, match="need the fold's motion model"):
        FUTURES["atcrf"](past, model, detection, np.random.default_rng(4), None)
    with pytest.raises(ValueError, match="needs the fold's motion model"):
        segment_labels(session, detection, model, ("atcrf",))
