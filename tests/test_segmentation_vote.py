"""Majority vote on known inputs, and the segment <-> per-frame label conversions."""

from __future__ import annotations

import numpy as np
import pytest

from stages.segmentation.vote import labeling_arrays, majority_vote, segments_from_labels, vote_labelings
from stages.segments import expand_sampled_segments, labels_from_segments
from stages.session import Labeling, SegmentLabel


def test_majority_vote_known_inputs():
    candidates = np.array(
        [
            [0, 0, 1, 2, 2],
            [0, 1, 1, 1, 3],
            [1, 1, 1, 2, 4],
        ]
    )
    # frame 0: 0,0,1 -> 0; frame 1: 0,1,1 -> 1; frame 2: all 1; frame 3: 2,1,2 -> 2;
    # frame 4: 2,3,4 three-way tie -> the first candidate's label 2.
    np.testing.assert_array_equal(majority_vote(candidates), [0, 1, 1, 2, 2])


def test_tie_goes_to_earliest_candidate_among_tied_labels():
    # Candidate 0 says 5 (count 1), candidates 1-4 split 2 vs 3 evenly: 3 comes first among the tied.
    candidates = np.array([[5], [3], [2], [2], [3]])
    np.testing.assert_array_equal(majority_vote(candidates), [3])


def test_vote_runs_per_column():
    # (candidates, frames, columns): sub-activity column and one affordance column.
    candidates = np.array([[[0, 7], [1, 7]], [[0, 2], [1, 2]], [[4, 2], [1, 7]]])
    np.testing.assert_array_equal(majority_vote(candidates), [[0, 2], [1, 7]])


def test_weighted_vote_counts_each_candidate_by_its_weight():
    candidates = np.array([[0, 2], [1, 2], [1, 3]])
    np.testing.assert_array_equal(majority_vote(candidates), [1, 2])
    np.testing.assert_array_equal(majority_vote(candidates, weights=[3.0, 1.0, 1.0]), [0, 2])
    np.testing.assert_array_equal(majority_vote(candidates, weights=[1.0, 1.0, 3.0]), [1, 3])
    np.testing.assert_array_equal(
        majority_vote(candidates, weights=[2.0, 1.0, 1.0]), [0, 2]
    )  # 2 against 2: the earliest


def test_vote_rejects_weights_that_do_not_fit():
    with pytest.raises(ValueError, match="need 2 positive candidate weights"):
        majority_vote(np.array([[0], [1]]), weights=[1.0])
    with pytest.raises(ValueError, match="need 2 positive candidate weights"):
        majority_vote(np.array([[0], [1]]), weights=[1.0, 0.0])


def test_vote_rejects_negative_labels():
    with pytest.raises(ValueError):
        majority_vote(np.array([[0, -1]]))


def test_labels_from_segments_with_gaps_and_columns():
    frames = labels_from_segments([(3, 4), (5, 7)], [2, 0], 9)
    np.testing.assert_array_equal(frames, [-1, -1, 2, 2, 0, 0, 0, -1, -1])
    both = labels_from_segments([(1, 2), (3, 3)], np.array([[1, 5], [2, 6]]), 3)
    np.testing.assert_array_equal(both, [[1, 5], [1, 5], [2, 6]])
    with pytest.raises(ValueError):
        labels_from_segments([(1, 4), (4, 6)], [0, 1], 6)  # overlap
    with pytest.raises(ValueError):
        labels_from_segments([(1, 7)], [0], 6)  # beyond the last frame


def test_segments_from_labels_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(50):
        frame_labels = np.repeat(rng.integers(0, 3, 8), rng.integers(1, 6, 8))
        segments, labels = segments_from_labels(frame_labels)
        np.testing.assert_array_equal(labels_from_segments(segments, labels, len(frame_labels)), frame_labels)
        assert np.all(labels[1:] != labels[:-1])  # runs are maximal
    segments, labels = segments_from_labels(np.array([[0, 1], [0, 1], [0, 2], [3, 2]]))
    assert segments == [(1, 2), (3, 3), (4, 4)]
    np.testing.assert_array_equal(labels, [[0, 1], [0, 2], [3, 2]])


def test_expand_sampled_segments():
    sampled = np.array([1, 6, 11, 16])  # stride 5 over 18 frames
    assert expand_sampled_segments([(1, 2), (3, 4)], sampled, 18) == [(1, 10), (11, 18)]
    assert expand_sampled_segments([(1, 1), (2, 4)], sampled, 18) == [(1, 5), (6, 18)]


def test_vote_labelings_combines_candidates_into_frames_and_segments():
    candidates = [
        ([(1, 4), (5, 10)], np.array([[0, 1], [2, 1]])),
        ([(1, 6), (7, 10)], np.array([[0, 1], [2, 3]])),
        ([(1, 5), (6, 10)], np.array([[0, 1], [2, 3]])),
    ]
    frames, segments, labels = vote_labelings(candidates, 10)
    # Frame 5: sub-activity 2, 0, 0 -> 0; frame 6: 2, 0, 2 -> 2. Affordance: 1 up to frame 6, then 3.
    np.testing.assert_array_equal(frames[:, 0], [0, 0, 0, 0, 0, 2, 2, 2, 2, 2])
    np.testing.assert_array_equal(frames[:, 1], [1, 1, 1, 1, 1, 1, 3, 3, 3, 3])
    assert segments == [(1, 5), (6, 6), (7, 10)]
    np.testing.assert_array_equal(labels, [[0, 1], [2, 1], [2, 3]])
    with pytest.raises(ValueError):
        vote_labelings([([(1, 4)], np.array([0]))], 10)  # does not cover the session


def test_labeling_arrays_uses_vocabulary_indices():
    labeling = Labeling(
        method="ground_truth",
        segmentation="ground_truth",
        activity="picking_objects",
        object_ids=(1, 2),
        segments=(
            SegmentLabel(20, 50, "reaching", ("reachable", "stationary")),
            SegmentLabel(51, 90, "moving", ("movable", "stationary")),
        ),
    )
    segments, labels = labeling_arrays(labeling)
    assert segments == [(20, 50), (51, 90)]
    np.testing.assert_array_equal(labels, [[0, 2, 1], [1, 0, 1]])
