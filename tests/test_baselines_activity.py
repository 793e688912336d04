"""Chance / max-class baselines and the high-level activity classifier."""

from __future__ import annotations

import numpy as np

from schemas.vocab import ACTIVITIES, ACTIVITY_INDEX
from stages.activity.classifier import N_FEATURES, fit_activity_classifier, session_descriptor
from stages.baselines.simple import chance_labels, class_frequencies, max_class_labels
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


def _labeling(subs: list[str], affs: list[str]) -> Labeling:
    segs = tuple(SegmentLabel(10 * i + 1, 10 * i + 10, s, (a,)) for i, (s, a) in enumerate(zip(subs, affs)))
    return Labeling("full", "ground_truth", "", (1,), segs)


def test_descriptor_shape_and_content() -> None:
    d = session_descriptor(
        _labeling(["reaching", "moving", "placing"], ["reachable", "movable", "placeable"]), ("box",)
    )
    assert d.shape == (N_FEATURES,)
    assert d[:10].sum() == 1.0  # frame shares of sub-activities


def test_classifier_separates_distinct_activity_patterns() -> None:
    patterns = {
        "arranging_objects": (["reaching", "moving", "placing"], ["reachable", "movable", "placeable"], ("box",)),
        "having_meal": (
            ["eating", "reaching", "moving", "drinking"],
            ["stationary", "reachable", "movable", "drinkable"],
            ("cup",),
        ),
        "making_cereal": (
            ["reaching", "moving", "pouring", "placing"],
            ["reachable", "movable", "pourable", "placeable"],
            ("bowl", "box", "milk"),
        ),
    }
    x, y = [], []
    for name, (subs, affs, types) in patterns.items():
        for _ in range(3):
            x.append(session_descriptor(_labeling(subs, affs), types))
            y.append(ACTIVITY_INDEX[name])
    model = fit_activity_classifier(np.array(x), np.array(y))
    assert [ACTIVITIES[i] for i in model.predict(np.array(x))] == [ACTIVITIES[i] for i in y]
    again = fit_activity_classifier(np.array(x), np.array(y))
    assert np.array_equal(model.weights, again.weights)
