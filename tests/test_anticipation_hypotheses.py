"""The anticipation record: shapes, ordering, and the top-3 of distinct labels per frame."""

import numpy as np
import pytest

from stages.anticipation.hypotheses import NULL_SUB_ACTIVITY, Anticipation, Hypothesis, horizon_frames


def _hyp(weight, subs, affs):
    return Hypothesis(weight, np.array(subs, dtype=np.int64), np.array(affs, dtype=np.int64))


def test_top_distinct_takes_the_best_hypotheses_with_different_labels_per_frame():
    a = Anticipation(
        "s",
        "markov",
        "ground_truth",
        10,
        0.2,
        (
            _hyp(0.5, [0, 0, 1], [[0], [0], [0]]),
            _hyp(0.3, [0, 1, 1], [[1], [1], [0]]),
            _hyp(0.2, [2, 3, 1], [[2], [0], [0]]),
        ),
    )
    assert a.top_distinct().tolist() == [[0, 2, -1], [0, 1, 3], [1, -1, -1]]
    assert a.top_distinct_affordances(2)[:, 0].tolist() == [[0, 1], [0, 1], [0, -1]]
    assert a.future_positions().tolist() == [11, 12, 13]


def test_null_unordered_and_empty_hypotheses_are_refused():
    with pytest.raises(ValueError, match="null"):
        _hyp(1.0, [NULL_SUB_ACTIVITY], [[0]])
    with pytest.raises(ValueError, match="best first"):
        Anticipation("s", "m", "ground_truth", 0, 1.0, (_hyp(0.2, [0], [[0]]), _hyp(0.8, [1], [[0]])))
    with pytest.raises(ValueError, match="no hypothesis for s at frame 3"):
        Anticipation("s", "m", "ground_truth", 3, 1.0, ())


def test_horizon_frames_at_the_nominal_rate():
    assert [horizon_frames(h, 14.0) for h in (1, 3, 10)] == [14, 42, 140]
    assert horizon_frames(0.01, 14.0) == 1
