"""Merge and split moves: valid segmentations, a Metropolis chain over the DP score, deterministic."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from stages.segmentation.dp import table_scorer, top_k_segmentations
from stages.segmentation.moves import ChainState, sampled_moves
from stages.segments import boundaries_of, segments_from_starts, starts_of, validate_segmentation


def random_table(rng: np.random.Generator, n_positions: int, max_length: int, n_labels: int = 3) -> np.ndarray:
    """A DP table (n_positions, max_length, n_labels) of random scores, -inf before position 0."""
    table = rng.normal(size=(n_positions, max_length, n_labels))
    starts = np.arange(n_positions)[:, None] - np.arange(max_length)[None, :]
    table[starts < 0] = -np.inf
    return table


def random_segmentation(rng: np.random.Generator, n: int, max_length: int) -> list[tuple[int, int]]:
    """Random boundaries until no segment is longer than max_length."""
    while True:
        n_boundaries = rng.integers(0, n)
        starts = (
            np.sort(rng.choice(np.arange(2, n + 1), size=n_boundaries, replace=False))
            if n > 1
            else np.array([], dtype=int)
        )
        segments = segments_from_starts(np.concatenate([[1], starts]).astype(int), n)
        if max(b - a + 1 for a, b in segments) <= max_length:
            return segments


def test_moves_keep_segmentations_valid_over_many_seeds():
    for seed in range(200):
        rng = np.random.default_rng(seed)
        n = int(rng.integers(2, 60))
        max_length = int(rng.integers(3, 12))
        scorer = table_scorer(random_table(rng, n, max_length), rng.normal(size=(3, 3)))
        base = random_segmentation(rng, n, max_length)
        temperature = (0.3, 1.0, math.inf)[seed % 3]
        previous = base
        for candidate in sampled_moves(
            base, scorer, n, max_length, n_candidates=6, temperature=temperature, proposals_per_candidate=1, seed=seed
        ):
            validate_segmentation(candidate, n)  # contiguous, covering, no empty segment
            positions = np.concatenate([np.arange(s, e + 1) for s, e in candidate])
            np.testing.assert_array_equal(positions, np.arange(1, n + 1))  # each position exactly once
            assert max(b - a + 1 for a, b in candidate) <= max_length  # the DP's limit holds
            # one proposal per candidate: at most one boundary removed or added
            assert len(set(boundaries_of(previous)) ^ set(boundaries_of(candidate))) <= 1
            previous = candidate


def longest(starts: np.ndarray, n: int) -> int:
    return int((np.append(starts[1:], n + 1) - starts).max())


def test_a_moves_score_is_that_of_the_new_segmentation_scored_afresh():
    rng = np.random.default_rng(4)
    n, max_length = 30, 7
    scorer = table_scorer(random_table(rng, n, max_length), rng.normal(size=(3, 3)), rng.normal(size=3))
    state = ChainState(starts_of(random_segmentation(rng, n, max_length)), n, scorer, max_length)
    refused = 0
    for _ in range(300):
        new_starts, first, last, rows, score = state.toggle(int(rng.integers(2, n + 1)))
        if longest(new_starts, n) > max_length:
            assert score == -np.inf
            refused += 1
            continue
        assert score == pytest.approx(ChainState(new_starts, n, scorer, max_length).score, abs=1e-9)
        if rng.random() < 0.5:
            state.accept(new_starts, first, last, rows)
            assert state.score == pytest.approx(score, abs=1e-9)
    assert refused > 0  # some merges would pass max_length


def test_the_chain_visits_segmentations_in_proportion_to_their_score():
    rng = np.random.default_rng(5)
    n, max_length, temperature = 4, 3, 1.5
    table = random_table(rng, n, max_length)
    transition = rng.normal(size=(3, 3))
    scorer = table_scorer(table, transition)
    every = [np.array((1, *b)) for r in range(n) for b in itertools.combinations(range(2, n + 1), r)]
    allowed = {tuple(s): ChainState(s, n, scorer, max_length).score for s in every if longest(s, n) <= max_length}
    weights = np.exp(np.array(list(allowed.values())) / temperature)
    expected = dict(zip(allowed, weights / weights.sum()))
    base = segments_from_starts(np.array([1, 2, 3, 4]), n)
    chain = sampled_moves(
        base, scorer, n, max_length, n_candidates=40_000, temperature=temperature, proposals_per_candidate=1, seed=1
    )
    counts: dict[tuple[int, ...], int] = {}
    for candidate in chain:
        key = tuple(starts_of(candidate).tolist())
        counts[key] = counts.get(key, 0) + 1
    assert set(counts) <= set(allowed)  # the segment of 4 positions (> max_length) is never visited
    for key, p in expected.items():
        assert counts.get(key, 0) / len(chain) == pytest.approx(p, abs=0.015)


def test_a_cold_chain_stays_at_the_dp_optimum():
    rng = np.random.default_rng(2)
    n, max_length = 40, 8
    scorer = table_scorer(random_table(rng, n, max_length), rng.normal(size=(3, 3)))
    (best,) = top_k_segmentations(n, scorer, max_length=max_length, top_k=1)
    chain = sampled_moves(best.segments, scorer, n, max_length, n_candidates=5, temperature=1e-6, seed=0)
    assert all(tuple(c) == best.segments for c in chain)
    hot = sampled_moves(best.segments, scorer, n, max_length, n_candidates=5, temperature=math.inf, seed=0)
    assert all(tuple(c) != best.segments for c in hot)


def test_candidates_are_deterministic_for_a_seed():
    rng = np.random.default_rng(0)
    scorer = table_scorer(random_table(rng, 50, 10), rng.normal(size=(3, 3)))
    base = [(1, 10), (11, 20), (21, 30), (31, 40), (41, 50)]
    first = sampled_moves(base, scorer, 50, 10, n_candidates=8, temperature=2.0, seed=3)
    assert first == sampled_moves(base, scorer, 50, 10, n_candidates=8, temperature=2.0, seed=3)
    assert first != sampled_moves(base, scorer, 50, 10, n_candidates=8, temperature=2.0, seed=4)
    assert len(first) == 8


def test_nothing_to_move_and_invalid_input():
    scorer = table_scorer(np.zeros((1, 1, 3)), np.zeros((3, 3)))
    assert sampled_moves([(1, 1)], scorer, 1, 1, n_candidates=5) == []  # one position: no boundary slot
    scorer = table_scorer(np.zeros((10, 10, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError):
        sampled_moves([(1, 5), (7, 10)], scorer, 10, 10)  # not contiguous
    with pytest.raises(ValueError):
        sampled_moves([(1, 10)], scorer, 10, 10, temperature=0.0)
    with pytest.raises(ValueError):
        sampled_moves([(1, 10)], scorer, 10, 10, proposals_per_candidate=0)
