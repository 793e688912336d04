"""Graph-based (Felzenszwalb-Huttenlocher) and uniform heuristic segmentations."""

from __future__ import annotations

import numpy as np
import pytest

from stages.evaluation.metrics import boundary_scores
from stages.segmentation.heuristic import (
    cap_segment_length,
    edge_weights,
    felzenszwalb_chain,
    graph_segmentation,
    heuristic_segmentations,
    median_filter3,
    merge_short_segments,
    uniform_segmentation,
)
from stages.segments import segments_from_starts, validate_segmentation

REST = np.array([[0, 0, -0.2], [0, 0, -0.5], [0, 0.2, -0.25], [0, -0.2, -0.25], [0.3, 0.2, -0.5], [0.3, -0.2, -0.5]])


def moves_and_pauses(seed: int, n_moves: int = 8, noise: float = 0.0005):
    """Head-relative joints (N, 6, 3) in metres: a hand moves at constant speed to a random target,
    then everything pauses; returns the joints and the true segments (pauses and moves)."""
    rng = np.random.default_rng(seed)
    current, pieces, starts = REST.copy(), [], [1]
    for m in range(n_moves):
        pause, move = int(rng.integers(15, 30)), int(rng.integers(25, 60))
        pieces.append(np.repeat(current[None], pause, axis=0))
        starts.append(starts[-1] + pause)
        target = current.copy()
        hand = 4 + m % 2
        target[hand] = REST[hand] + rng.uniform([-0.1, -0.3, -0.1], [0.5, 0.3, 0.4])
        pieces.append(current[None] + np.linspace(0, 1, move)[:, None, None] * (target - current)[None])
        starts.append(starts[-1] + move)
        current = target
    pieces.append(np.repeat(current[None], 20, axis=0))
    joints = np.concatenate(pieces)
    joints = joints + rng.normal(0, noise, joints.shape)
    return joints, segments_from_starts(starts, len(joints))


# The rate of change (a second difference) is noisier: it finds the pauses with extra boundaries.
@pytest.mark.parametrize("method, threshold, min_precision", [("distance", 5.0, 0.85), ("rate", 5.0, 0.6)])
def test_graph_segmentation_finds_the_pause_boundaries(method, threshold, min_precision):
    for seed in range(5):
        joints, truth = moves_and_pauses(seed)
        segments = graph_segmentation(joints, method, threshold, max_length=1000)
        validate_segmentation(segments, len(joints))
        scores = boundary_scores(segments, truth, tolerance=5)
        assert scores.recall >= 0.8, (seed, scores)
        assert scores.precision >= min_precision, (seed, scores)


def test_a_still_sequence_is_one_capped_run():
    joints = np.repeat(REST[None], 120, axis=0)
    assert graph_segmentation(joints, "distance", 5.0, max_length=50) == [(1, 40), (41, 80), (81, 120)]


def test_felzenszwalb_chain_by_hand():
    weights = np.array([0.0, 0.0, 5.0, 0.0, 0.0])  # six frames, one heavy edge in the middle
    np.testing.assert_array_equal(felzenszwalb_chain(weights, 1.0), [1, 4])
    np.testing.assert_array_equal(felzenszwalb_chain(weights, 100.0), [1])
    # Threshold 0 merges only zero-weight edges into zero-internal components.
    np.testing.assert_array_equal(felzenszwalb_chain(np.array([0.0, 1.0, 0.0]), 0.0), [1, 3])


def test_median_filter_is_a_median_not_a_minimum():
    values = np.array([0.0, 5.0, 1.0, 9.0, 2.0])
    np.testing.assert_array_equal(median_filter3(values), [0.0, 1.0, 5.0, 2.0, 2.0])


def test_edge_weights_are_sums_of_joint_distances_and_their_change():
    joints = np.zeros((4, 2, 3))
    joints[:, 0, 0] = [0.0, 3.0, 6.0, 6.0]  # joint 0 moves 3 along x twice, then stops
    joints[:, 1, 1] = [0.0, 0.0, 4.0, 8.0]
    # After the median filter: joint 0 x = 0, 3, 6, 6; joint 1 y = 0, 0, 4, 8.
    np.testing.assert_allclose(edge_weights(joints, "distance"), [3.0, 3.0 + 4.0, 4.0])
    np.testing.assert_allclose(edge_weights(joints, "rate"), [0.0, 0.0 + 4.0, 3.0 + 0.0])
    joints[2, 0, 0] = np.nan
    assert np.isfinite(edge_weights(joints, "distance")).all()
    with pytest.raises(ValueError):
        edge_weights(joints, "speed")


@pytest.mark.parametrize(
    "lengths, expected",
    [
        ([10, 1, 1, 1, 1, 1, 1, 10], [10, 6, 10]),  # a burst of tiny segments fuses
        ([10, 1, 10], [11, 10]),
        ([2, 10], [12]),
        ([10, 2], [12]),
        ([3], [3]),
    ],
)
def test_merge_short_segments(lengths, expected):
    starts = np.concatenate([[1], 1 + np.cumsum(lengths)[:-1]])
    merged = merge_short_segments(starts, sum(lengths), 4)
    np.testing.assert_array_equal(np.diff(np.append(merged, sum(lengths) + 1)), expected)


def test_cap_segment_length_cuts_equal_pieces():
    np.testing.assert_array_equal(cap_segment_length(np.array([1, 11]), 111, 50), [1, 11, 44, 78])


def test_uniform_segmentation():
    assert uniform_segmentation(100, 30) == [(1, 30), (31, 60), (61, 90), (91, 100)]
    assert uniform_segmentation(100, 30, 15) == [(1, 15), (16, 45), (46, 75), (76, 100)]
    assert uniform_segmentation(62, 30) == [(1, 30), (31, 62)]  # a 2-frame tail merges back


def test_heuristic_candidates_are_valid_named_and_deterministic():
    joints, _ = moves_and_pauses(1)
    candidates = heuristic_segmentations(joints)
    assert len(candidates) == 2 * 4 + 3 * 2
    assert "fh_distance_c5" in candidates and "uniform_50_25" in candidates
    for segments in candidates.values():
        validate_segmentation(segments, len(joints))
        assert all(4 <= e - s + 1 for s, e in segments)
    fh = [v for k, v in candidates.items() if k.startswith("fh_")]
    assert all(e - s + 1 <= 50 for segments in fh for s, e in segments)
    assert candidates == heuristic_segmentations(joints)
