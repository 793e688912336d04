"""The anticipation record: shapes, ordering, identical futures merged, the top-k."""

import numpy as np
import pytest

from stages.anticipation.hypotheses import (
    NULL_SUB_ACTIVITY,
    Anticipation,
    Hypothesis,
    horizon_frames,
    merge_identical,
)


def _hyp(weight, subs, affs):
    return Hypothesis(weight, np.array(subs, dtype=np.int64), np.array(affs, dtype=np.int64))


def test_identical_futures_merge_into_one_hypothesis_with_their_summed_weight():
    merged = merge_identical(
        [_hyp(1.0, [0, 1], [[0], [0]]), _hyp(2.0, [2, 2], [[1], [1]]), _hyp(2.0, [0, 1], [[0], [0]])]
    )
    assert [h.weight for h in merged] == [0.6, 0.4]
    assert merged[0].sub_activity.tolist() == [0, 1]
    a = Anticipation("s", "markov", "ground_truth", 10, 0.2, merged)
    assert a.future_positions().tolist() == [11, 12]
    assert [h.sub_activity.tolist() for h in a.top(1)] == [[0, 1]]


def test_equal_weights_keep_the_order_of_first_appearance():
    merged = merge_identical([_hyp(1.0, [3], [[0]]), _hyp(1.0, [1], [[0]]), _hyp(1.0, [2], [[0]])])
    assert [int(h.sub_activity[0]) for h in merged] == [3, 1, 2]


def test_null_unordered_empty_and_weightless_hypotheses_are_refused():
    with pytest.raises(ValueError, match="null"):
        _hyp(1.0, [NULL_SUB_ACTIVITY], [[0]])
    with pytest.raises(ValueError, match="shapes disagree"):
        _hyp(1.0, [0, 1], [[0]])
    with pytest.raises(ValueError, match="best first"):
        Anticipation("s", "m", "ground_truth", 0, 1.0, (_hyp(0.2, [0], [[0]]), _hyp(0.8, [1], [[0]])))
    with pytest.raises(ValueError, match="no hypothesis for s at frame 3"):
        Anticipation("s", "m", "ground_truth", 3, 1.0, ())
    with pytest.raises(ValueError, match="positive"):
        merge_identical([_hyp(0.0, [0], [[0]])])


def test_horizon_frames_at_the_nominal_rate():
    assert [horizon_frames(h, 14.0) for h in (1, 3, 10)] == [14, 42, 140]
    assert horizon_frames(0.01, 14.0) == 1
