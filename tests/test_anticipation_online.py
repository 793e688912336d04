"""The online discipline, by test: for every method and both segmentations, the anticipation at
F of a session truncated at F equals that of the whole session, and changing frames after F
changes no anticipation at or before F; points, seeds, and the next-segment protocol."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stages.anticipation.hypotheses import NULL_SUB_ACTIVITY, Anticipation
from stages.anticipation.methods import METHODS
from stages.anticipation.observe import observe, truncate_session
from stages.anticipation.online import (
    RESEGMENTING,
    all_objects_placed,
    anticipate_methods,
    anticipate_session,
    anticipation_points,
    first_point,
)
from stages.anticipation.particles import NOTHING_COMMITTED, committed_at, online_params, resegmented
from stages.segmentation.candidates import SegmentationParams
from stages.session import Session
from tests.anticipation_data import TEST, fold_models, fold_motion, fold_segmentation_terms, simulated_session

SEGMENTATIONS = ("ground_truth", "heuristic")


def same(a: list[Anticipation], b: list[Anticipation]) -> bool:
    """Equal anticipations: keys, and every hypothesis' weight and arrays exactly."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if (x.session_id, x.method, x.segmentation, x.observed_until, x.horizon_s) != (
            y.session_id,
            y.method,
            y.segmentation,
            y.observed_until,
            y.horizon_s,
        ) or len(x.hypotheses) != len(y.hypotheses):
            return False
        for h, k in zip(x.hypotheses, y.hypotheses):
            if h.weight != k.weight or h.sub_activity.tobytes() != k.sub_activity.tobytes():
                return False
            if h.affordance.tobytes() != k.affordance.tobytes():
                return False
            if (h.trajectory is None) != (k.trajectory is None) or (
                h.trajectory is not None and h.trajectory.tobytes() != k.trajectory.tobytes()
            ):
                return False
    return True


def changed_after(session: Session, f: int) -> Session:
    """The session with every frame after position f moved and its objects displaced."""
    joints = session.joint_positions.copy()
    joints[f + 1 :] += np.random.default_rng(0).normal(0.0, 0.2, joints[f + 1 :].shape)
    centroids = session.object_centroids.copy()
    centroids[f + 1 :] += 0.3
    return replace(session, joint_positions=joints, object_centroids=centroids)


@pytest.fixture(scope="module")
def models():
    return fold_models()


@pytest.fixture(scope="module")
def motion():
    return fold_motion()


@pytest.fixture(scope="module")
def terms() -> SegmentationParams:
    return fold_segmentation_terms()


@pytest.fixture(scope="module")
def session() -> Session:
    return simulated_session(*TEST[0])


@pytest.mark.parametrize("segmentation", SEGMENTATIONS)
def test_a_truncated_session_anticipates_as_the_whole_one(models, motion, terms, session, segmentation) -> None:
    """(With the learnt segmentation terms that 'full' segments a past by.)"""
    detection, model = models
    points = anticipation_points(session)
    f = points[5]
    kwargs = {"motion": motion, "segmentation_params": terms}
    whole = anticipate_methods(session, detection, model, METHODS, segmentation, at=points[4:6], **kwargs)
    cut = anticipate_methods(
        truncate_session(session, f + 1), detection, model, METHODS, segmentation, at=[f], **kwargs
    )
    for method in METHODS:
        at_f = [a for a in whole[method] if a.observed_until == f]
        assert len(at_f) == 3 and same(at_f, cut[method]), method
        # the test can fail: the point before F anticipates otherwise
        assert not same([a for a in whole[method] if a.observed_until == points[4]], cut[method])


@pytest.mark.parametrize("segmentation", SEGMENTATIONS)
def test_changing_frames_after_f_changes_nothing_up_to_f(models, motion, session, segmentation) -> None:
    detection, model = models
    points = anticipation_points(session)
    f = points[8]
    at = [points[0], points[7], f, points[9]]
    before = anticipate_methods(session, detection, model, METHODS, segmentation, at=at, motion=motion)
    after = anticipate_methods(changed_after(session, f), detection, model, METHODS, segmentation, at=at, motion=motion)
    for method in METHODS:
        up_to_f = [a for a in before[method] if a.observed_until <= f]
        assert same(up_to_f, [a for a in after[method] if a.observed_until <= f]), method
    # frames after F do matter to the point after F (for the methods that read the frames)
    later = [m for m in METHODS if not same(before[m][-3:], after[m][-3:])]
    assert {"nn_exemplar", "atcrf_discrete", "atcrf", "full"} <= set(later)


def test_points_start_at_the_first_segment_end_every_half_second(session) -> None:
    first_end = int(np.searchsorted(session.frames, session.ground_truth.segments[0].end_frame))
    points = anticipation_points(session)
    assert points[0] == first_end and set(np.diff(points)) == {7} and points[-1] > session.n_frames - 8
    assert anticipation_points(session, every_s=1.0)[:2] == [first_end, first_end + 14]
    unlabelled = replace(session, ground_truth=None)
    start = first_point(unlabelled)
    assert 0 < start < first_end + 60
    # online: the prefix up to the start decides it
    assert first_point(truncate_session(unlabelled, start + 1)) == start


def test_results_are_seeded_and_never_null(models, session) -> None:
    detection, model = models
    at = anticipation_points(session)[::20]
    one = anticipate_session(session, detection, model, "chance", "ground_truth", at=at, seed=1)
    assert same(one, anticipate_session(session, detection, model, "chance", "ground_truth", at=at, seed=1))
    assert not same(one, anticipate_session(session, detection, model, "chance", "ground_truth", at=at, seed=2))
    # a point's randomness does not depend on the points before it
    assert same(one[-3:], anticipate_session(session, detection, model, "chance", "ground_truth", at=at[-1:], seed=1))
    for a in one:
        assert len(a.hypotheses) == 9 and abs(sum(h.weight for h in a.hypotheses) - 1) < 1e-12
        assert (np.stack([h.sub_activity for h in a.top(3)]) != NULL_SUB_ACTIVITY).all()


def test_next_segment_predictions_label_every_next_segment(models, session) -> None:
    from stages.anticipation.online import next_segment_predictions

    detection, model = models
    n_segments = len(session.ground_truth.segments)
    for method in ("markov", "nn_exemplar"):
        sub, aff = next_segment_predictions(session, detection, model, method)
        assert sub.shape == (n_segments - 1,) and aff.shape == (n_segments - 1, session.n_objects)
        assert (sub != NULL_SUB_ACTIVITY).all()
    # a session of one labelled segment has no next segment to anticipate; one without any is refused
    truth = session.ground_truth
    one = replace(session, ground_truth=replace(truth, segments=truth.segments[:1]))
    sub, aff = next_segment_predictions(one, detection, model, "markov")
    assert sub.shape == (0,) and aff.shape == (0, session.n_objects)
    with pytest.raises(ValueError, match="needs labelled segments"):
        next_segment_predictions(replace(session, ground_truth=replace(truth, segments=())), detection, model, "markov")


def test_a_session_at_another_rate_is_refused(models, session) -> None:
    detection, model = models
    other = replace(session, info=replace(session.info, rate_hz=30.0))
    with pytest.raises(ValueError, match="resample the session first"):
        anticipate_session(other, detection, model, "markov", "ground_truth", at=[50])
    with pytest.raises(ValueError, match="unknown anticipation methods"):
        anticipate_session(session, detection, model, "oracle", "ground_truth", at=[50])


def test_anticipation_starts_once_every_object_has_been_seen_in_3d():
    session = simulated_session(*TEST[0])
    centroids = session.object_centroids.copy()
    centroids[:, 1] = np.nan
    centroids[200:, 1] = session.object_centroids[200:, 1]  # the second object first seen at position 200
    late = replace(session, object_centroids=centroids)
    assert all_objects_placed(late) == max(all_objects_placed(session), 200)
    assert first_point(late) == max(first_point(session), all_objects_placed(late))
    assert first_point(late) > first_point(session)


def test_a_lookback_over_the_whole_session_is_the_whole_prefix(models, motion, terms, session) -> None:
    detection, model = models
    at = anticipation_points(session)[6:9]
    kwargs = {"motion": motion, "segmentation_params": terms, "at": at}
    methods = list(RESEGMENTING)
    whole = anticipate_methods(session, detection, model, methods, "heuristic", lookback_s=None, **kwargs)
    covering = anticipate_methods(session, detection, model, methods, "heuristic", lookback_s=1e6, **kwargs)
    short = anticipate_methods(session, detection, model, methods, "heuristic", lookback_s=0.5, **kwargs)
    for method in methods:
        assert same(whole[method], covering[method]), method
    assert not all(same(whole[m], short[m]) for m in methods)  # a short lookback does change the past


def test_the_lookback_commits_segments_and_keeps_them(models, terms, session) -> None:
    """At each protocol point the re-segmented past begins with the segments committed before it,
    with their committed labels; segments are committed once they ended more than the lookback
    before a point, so that later points re-segment only what follows."""
    detection, model = models
    lookback = 14
    committed = NOTHING_COMMITTED
    sizes = []
    for t in anticipation_points(session):
        past = observe(session, t, "heuristic", detection, model.stride, model.contact_m)
        found = resegmented(past, detection, online_params(terms, model.stride, t), model.contact_m, committed)
        n = len(committed.ends)
        assert found.starts[0] == 0 and found.ends[-1] == t and np.all(found.starts[1:] == found.ends[:-1] + 1)
        kept = (found.starts[:n], found.ends[:n], found.labels.sub_activity[:n], found.labels.affordance[:n])
        wanted = (committed.starts, committed.ends, committed.labels.sub_activity, committed.labels.affordance)
        assert [x.tolist() for x in kept] == [x.tolist() for x in wanted]
        committed = committed_at(found, committed, lookback)
        assert np.all(committed.ends < t - lookback) and len(committed.ends) < found.n_segments
        sizes.append(len(committed.ends))
    assert sizes[0] == 0 and sizes[-1] >= 2 and sizes == sorted(sizes)


@pytest.mark.parametrize("lookback_s", [0.5, -1.0])
def test_a_short_lookback_keeps_the_online_discipline(models, motion, terms, session, lookback_s) -> None:
    """A truncated session anticipates as the whole one, the commitments being made at the
    protocol's points whichever points are asked for; a negative lookback is refused."""
    detection, model = models
    points = anticipation_points(session)
    f = points[10]
    kwargs = {"motion": motion, "segmentation_params": terms, "lookback_s": lookback_s}
    methods = list(RESEGMENTING)
    if lookback_s < 0:
        with pytest.raises(ValueError, match="lookback_s must be None or at least 0"):
            anticipate_methods(session, detection, model, methods, "heuristic", at=[f], **kwargs)
        return
    whole = anticipate_methods(session, detection, model, methods, "heuristic", at=points[9:11], **kwargs)
    cut = anticipate_methods(truncate_session(session, f + 1), detection, model, methods, "heuristic", at=[f], **kwargs)
    for method in methods:
        assert same([a for a in whole[method] if a.observed_until == f], cut[method]), method
