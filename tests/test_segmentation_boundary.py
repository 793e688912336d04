"""Boundary evidence for the DP: window means, the positions labelled as boundaries, the logistic
regression, a model learnt on one session finding the boundaries of another, and the DP's start
scores."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from features_synthetic import synthetic_session

from schemas.vocab import JOINT_INDEX
from stages.crf.graph import K_SUB_ACTIVITIES
from stages.features.frame import frame_quantities
from stages.segmentation.boundary import (
    fit_boundary_model,
    fit_boundary_model_on,
    positions_with_boundary,
    window_means,
)
from stages.segmentation.dp import top_k_segmentations
from stages.segmentation.scorer import AdditiveScorer

STRIDE = 5


def test_window_means_equal_direct_means() -> None:
    rng = np.random.default_rng(0)
    signal = rng.normal(size=(40, 2, 3))
    at = np.array([0, 1, 7, 20, 39])
    before, after = window_means(signal, at, 6)
    for i, f in enumerate(at):
        left, right = signal[max(f - 6, 0) : f], signal[f : f + 6]
        np.testing.assert_allclose(before[i], (left if len(left) else right).mean(axis=0))
        np.testing.assert_allclose(after[i], right.mean(axis=0))


def test_each_true_boundary_labels_its_nearest_position() -> None:
    labels = positions_with_boundary([12, 13, 30, 2, 61], n_positions=12, stride=STRIDE)
    # 12 -> 2 (frame 10), 13 -> 3 (frame 15), 30 -> 6; 2 -> position 0 and 61 -> 12 are no boundaries
    np.testing.assert_array_equal(np.flatnonzero(labels), [2, 3, 6])


def test_logistic_regression_ranks_by_the_informative_column() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(400, 3))
    y = x[:, 1] + 0.3 * rng.normal(size=400) > 1.0
    model = fit_boundary_model(x, y)
    assert model.weights[1] > 5 * np.abs(model.weights[[0, 2]]).max()
    with pytest.raises(ValueError, match="with and without"):
        fit_boundary_model(x, np.zeros(400, dtype=bool))


def stop_and_go_session(segments: tuple[tuple[int, int], ...], seed: int):
    """A synthetic session whose right hand (and the object it carries) moves during every other
    segment and rests during the others, so that each true boundary is a start or a stop."""
    session = synthetic_session(n_frames=segments[-1][1], segments=segments, seed=seed)
    moving = np.zeros(session.n_frames)
    for i, (a, b) in enumerate(segments):
        moving[a - 1 : b] = i % 2
    path = np.cumsum(moving)[:, None] * np.array([0.0, 0.03, 0.0])
    hand = JOINT_INDEX["RIGHT_HAND"]
    joints = session.joint_positions.copy()
    joints[:, hand] = joints[0, hand] + path + np.random.default_rng(seed).normal(0.0, 0.005, (session.n_frames, 3))
    centroids = session.object_centroids.copy()
    centroids[:, 0] = joints[:, hand] + np.array([0.1, 0.0, 0.0])
    return replace(session, joint_positions=joints, object_centroids=centroids)


def test_model_learnt_on_one_session_finds_the_boundaries_of_another() -> None:
    train = stop_and_go_session(((1, 25), (26, 60), (61, 90), (91, 130), (131, 150), (151, 200)), seed=2)
    test = stop_and_go_session(((1, 40), (41, 70), (71, 120), (121, 145), (146, 180)), seed=3)
    model = fit_boundary_model_on([(frame_quantities(train), train.ground_truth)], STRIDE)
    frames = frame_quantities(test)
    positions = np.arange(-(-frames.n_frames // STRIDE))
    log_odds = model.log_odds(frames, positions * STRIDE)
    true = positions_with_boundary([s.start_frame - 1 for s in test.ground_truth.segments[1:]], len(positions), STRIDE)
    top = np.sort(np.argsort(-log_odds)[: true.sum()])
    assert np.all(np.abs(top[:, None] - np.flatnonzero(true)[None, :]).min(axis=1) <= 1)


def test_start_scores_move_the_dp_boundary() -> None:
    n_positions, length = 12, 12
    table = np.full((n_positions, length, K_SUB_ACTIVITIES), -np.inf)
    for end in range(n_positions):
        table[end, : end + 1] = -1.0  # every segment costs 1, whatever its label and length
    scorer = AdditiveScorer(
        table, np.zeros((K_SUB_ACTIVITIES, K_SUB_ACTIVITIES)), np.arange(n_positions) * STRIDE + 1, n_positions * STRIDE
    )
    (alone,) = top_k_segmentations(n_positions, scorer, max_length=length, top_k=1)
    assert alone.segments == ((1, n_positions),)
    scores = np.full(n_positions, -3.0)
    scores[7] = 2.5  # a boundary before position 7 (0-based) pays for its extra segment
    (moved,) = top_k_segmentations(n_positions, scorer.with_start_scores(scores), max_length=length, top_k=1)
    assert moved.segments == ((1, 7), (8, n_positions))
    with pytest.raises(ValueError, match="one start score per position"):
        scorer.with_start_scores(np.zeros(3))
