"""Chance / max-class baselines and the high-level activity classifier."""

from __future__ import annotations

import numpy as np
import pytest
from features_synthetic import HAND_VELOCITY, synthetic_session

from schemas.vocab import ACTIVITIES, ACTIVITY_INDEX, AFFORDANCE_INDEX, AFFORDANCES, SUB_ACTIVITIES, SUB_ACTIVITY_INDEX
from stages.activity.classifier import N_FEATURES, fit_activity_classifier, session_descriptor
from stages.baselines.simple import chance_labels, class_frequencies, max_class_labels
from stages.features.segment import FeatureSet, raw_features
from stages.session import Labeling, SegmentLabel


def test_chance_draws_only_allowed_labels_reproducibly() -> None:
    allowed = np.zeros((500, 5), bool)
    allowed[:, [1, 3]] = True
    allowed[:10, :] = True
    a = chance_labels(allowed, seed=7)
    assert np.array_equal(a, chance_labels(allowed, seed=7))
    assert set(a[10:]) == {1, 3}
    assert 0.4 < np.mean(a[10:] == 1) < 0.6


def test_max_class_respects_allowed_labels() -> None:
    freq = class_frequencies(np.array([0, 0, 0, 2, 2, 1]), 4)
    assert freq.tolist() == [3, 1, 2, 0]
    allowed = np.array([[True, True, True, True], [False, True, True, False], [False, False, False, True]])
    assert max_class_labels(allowed, freq).tolist() == [0, 2, 3]


def _labeling(subs: list[str], affs: list[tuple[str, str]]) -> Labeling:
    """Segments of the synthetic session's three (1-10, 11-25, 26-40), one affordance per object."""
    bounds = ((1, 10), (11, 25), (26, 40))
    segs = tuple(SegmentLabel(a, b, s, aff) for (a, b), s, aff in zip(bounds, subs, affs))
    return Labeling("full", "ground_truth", "", (1, 2), segs)


def _features(rises: bool = True) -> FeatureSet:
    """Features of the synthetic session (object 1 rides with the hand, rising 5 mm a frame), or
    of its mirror in height (object 1 falling) when `rises` is False."""
    session = synthetic_session()
    if not rises:
        z = session.object_centroids[:, 0, 2]
        session.object_centroids[:, 0, 2] = 2 * z[0] - z
    return raw_features(session, stride=1)


FETCH_PLACE = (["reaching", "moving", "placing"], [("reachable",) * 2, ("movable", "stationary"), ("placeable",) * 2])


def test_descriptor_shape_and_content() -> None:
    subs, affs = FETCH_PLACE
    d = session_descriptor(_labeling(subs, list(affs[:2]) + [("placeable", "containable")]), _features())
    assert d.shape == (N_FEATURES,)
    k2, k1 = len(SUB_ACTIVITIES), len(AFFORDANCES)
    np.testing.assert_allclose(d[:k2][[SUB_ACTIVITY_INDEX[s] for s in subs]], [10 / 40, 15 / 40, 15 / 40])
    by_sub = d[k2 + k1 : k2 + k1 + k2 * k1].reshape(k2, k1)
    assert by_sub[SUB_ACTIVITY_INDEX["placing"], AFFORDANCE_INDEX["containable"]] == 1.0
    assert by_sub[SUB_ACTIVITY_INDEX["moving"], AFFORDANCE_INDEX["containable"]] == 0.0
    assert by_sub[SUB_ACTIVITY_INDEX["moving"], AFFORDANCE_INDEX["movable"]] == 1.0
    # object 1 is movable in the frames 11-25 only: 14 frame steps of 5 mm, in tenths of a metre
    assert d[-1] == pytest.approx(14 * HAND_VELOCITY[2] / 0.1)


def test_descriptor_refuses_features_of_another_segmentation() -> None:
    subs, affs = FETCH_PLACE
    labeling = _labeling(subs[:2], list(affs[:2]))
    with pytest.raises(ValueError, match="2 labelled segments but features of 3"):
        session_descriptor(labeling, _features())


def test_classifier_separates_activities_of_the_same_labels_by_what_was_observed() -> None:
    subs, affs = FETCH_PLACE
    patterns = {
        "stacking_objects": (_labeling(subs, list(affs)), _features(rises=True)),
        "unstacking_objects": (_labeling(subs, list(affs)), _features(rises=False)),
        "microwaving_food": (_labeling(subs, list(affs[:2]) + [("placeable", "containable")]), _features()),
        "taking_food": (_labeling(subs, [affs[0], ("movable", "containable"), affs[2]]), _features()),
    }
    x = np.array([session_descriptor(labeling, features) for labeling, features in patterns.values() for _ in range(3)])
    y = np.array([ACTIVITY_INDEX[name] for name in patterns for _ in range(3)])
    model = fit_activity_classifier(x, y)
    assert [ACTIVITIES[i] for i in model.predict(x)] == [ACTIVITIES[i] for i in y]
    again = fit_activity_classifier(x, y)
    assert np.array_equal(model.weights, again.weights)
