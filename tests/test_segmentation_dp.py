"""The DP of Eq. 13 against exhaustive search over all labelled segmentations of short sequences."""

from __future__ import annotations

import numpy as np
import pytest

from stages.segmentation.dp import (
    FunctionScorer,
    backward_messages,
    best_with_segment_count,
    default_max_length,
    fixed_scores,
    forward_messages,
    segment_node_rows,
    segmentation_score,
    table_scorer,
    top_k_segmentations,
)
from stages.segments import validate_segmentation


def compositions(n: int, max_part: int):
    """Every way to write n as an ordered sum of parts 1..max_part."""
    if n == 0:
        yield ()
        return
    for first in range(1, min(max_part, n) + 1):
        for rest in compositions(n - first, max_part):
            yield (first,) + rest


def exhaustive_scores(table, transition, start, n, max_length):
    """For every segmentation: the scores of all its labellings (array over label sequences)."""
    n_labels = transition.shape[0]
    out = {}
    for parts in compositions(n, max_length):
        ends = np.cumsum(parts) - 1
        node = table[ends, np.asarray(parts) - 1]  # (m, K)
        labels = np.indices((n_labels,) * len(parts)).reshape(len(parts), -1).T  # (K^m, m)
        scores = start[labels[:, 0]] + node[np.arange(len(parts)), labels].sum(axis=1)
        scores += transition[labels[:, :-1], labels[:, 1:]].sum(axis=1)
        out[parts] = scores
    return out


def random_problem(rng, n, max_length, n_labels, integer=False):
    shape = (n, max_length, n_labels)
    if integer:  # few distinct values: many ties
        return (
            rng.integers(-2, 3, shape).astype(float),
            rng.integers(-2, 3, (n_labels, n_labels)).astype(float),
            rng.integers(-1, 2, n_labels).astype(float),
        )
    return rng.normal(size=shape), rng.normal(size=(n_labels, n_labels)), rng.normal(size=n_labels)


CASES = [(12, 6, 2), (12, 3, 2), (9, 4, 3), (7, 7, 3), (5, 2, 4), (1, 3, 3), (2, 1, 2)]


@pytest.mark.parametrize("n, max_length, n_labels", CASES)
@pytest.mark.parametrize("integer", [False, True])
@pytest.mark.parametrize("distinct", [True, False])
def test_top_k_equals_exhaustive_search(n, max_length, n_labels, integer, distinct):
    rng = np.random.default_rng(n * 100 + max_length * 10 + n_labels + integer)
    for _ in range(3):
        table, transition, start = random_problem(rng, n, max_length, n_labels, integer)
        scorer = table_scorer(table, transition, start)
        every = exhaustive_scores(table, transition, start, n, max_length)
        if distinct:
            ranked = sorted((s.max() for s in every.values()), reverse=True)
        else:
            ranked = sorted(np.concatenate(list(every.values())), reverse=True)
        for top_k in (1, 2, 3):
            results = top_k_segmentations(n, scorer, max_length=max_length, top_k=top_k, distinct=distinct)
            assert len(results) == min(top_k, len(ranked))
            np.testing.assert_allclose([r.score for r in results], ranked[: len(results)], atol=1e-9)
            for r in results:
                validate_segmentation(r.segments, n)
                assert all(e - s + 1 <= max_length for s, e in r.segments)
                assert r.score == pytest.approx(segmentation_score(r.segments, r.labels, scorer))
            keys = [r.segments if distinct else (r.segments, r.labels) for r in results]
            assert len(set(keys)) == len(keys)
            if distinct:  # each returned segmentation carries its best labelling
                for r in results:
                    parts = tuple(e - s + 1 for s, e in r.segments)
                    assert r.score == pytest.approx(every[parts].max())


@pytest.mark.parametrize("n, max_length, n_labels", CASES)
def test_best_with_segment_count_equals_exhaustive_search(n, max_length, n_labels):
    rng = np.random.default_rng(n * 100 + max_length * 10 + n_labels)
    table, transition, start = random_problem(rng, n, max_length, n_labels)
    scorer = table_scorer(table, transition, start)
    every = exhaustive_scores(table, transition, start, n, max_length)
    for count in range(1, n + 2):
        best = max((s.max() for parts, s in every.items() if len(parts) == count), default=None)
        found = best_with_segment_count(n, scorer, count, max_length=max_length)
        if best is None:
            assert found is None
            continue
        assert found is not None and len(found.segments) == count
        assert found.score == pytest.approx(best)
        assert found.score == pytest.approx(segmentation_score(found.segments, found.labels, scorer))
        assert all(e - s + 1 <= max_length for s, e in found.segments)


def test_viterbi_messages_give_the_best_over_every_labelling():
    rng = np.random.default_rng(8)
    n, max_length = 9, 4
    table, transition, start = random_problem(rng, n, max_length, 3)
    scorer = table_scorer(table, transition, start)
    assert all(np.array_equal(x, y) for x, y in zip(fixed_scores(scorer), (transition, start)))
    for parts, scores in exhaustive_scores(table, transition, start, n, max_length).items():
        nodes = segment_node_rows(np.cumsum((1,) + parts[:-1]), n, scorer)
        forward, backward = forward_messages(nodes, transition, start), backward_messages(nodes, transition)
        assert forward[-1].max() == pytest.approx(scores.max())
        # through every segment, the best before it and the best after it join to the same best
        np.testing.assert_allclose((forward + backward).max(axis=1), scores.max(), atol=1e-9)


def test_segments_longer_than_max_length_are_never_used():
    n, max_length, n_labels = 10, 3, 2
    table = np.zeros((n, max_length, n_labels))
    table[:, max_length - 1, :] = 5.0  # long segments are attractive, but capped
    results = top_k_segmentations(n, table_scorer(table, np.zeros((2, 2))), max_length=max_length)
    assert all(e - s + 1 <= max_length for r in results for s, e in r.segments)


def test_forbidden_labels_with_minus_infinity_are_avoided():
    n, n_labels = 8, 3
    table = np.random.default_rng(0).normal(size=(n, 4, n_labels))
    table[..., 1] = -np.inf
    results = top_k_segmentations(n, table_scorer(table, np.zeros((3, 3))), max_length=4, top_k=3)
    assert all(1 not in r.labels for r in results)


def test_deterministic_and_callable_scorer_matches_table():
    rng = np.random.default_rng(7)
    table, transition, start = random_problem(rng, 40, 8, 5)
    by_table = top_k_segmentations(40, table_scorer(table, transition, start), max_length=8)
    by_function = top_k_segmentations(
        40, FunctionScorer(lambda e, m: table[e, :m].copy(), transition, start), max_length=8
    )
    assert by_table == by_function == top_k_segmentations(40, table_scorer(table, transition, start), max_length=8)


def test_table_scorer_pickles():
    import pickle

    rng = np.random.default_rng(3)
    table, transition, start = random_problem(rng, 10, 4, 3)
    scorer = pickle.loads(pickle.dumps(table_scorer(table, transition, start)))
    assert top_k_segmentations(10, scorer, max_length=4) == top_k_segmentations(
        10, table_scorer(table, transition, start), max_length=4
    )


def test_bad_scorer_output_is_reported():
    bad_shape = FunctionScorer(lambda e, m: np.zeros((m, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="shape"):
        top_k_segmentations(5, bad_shape, max_length=2)
    with_nan = FunctionScorer(lambda e, m: np.full((m, 3), np.nan), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="NaN"):
        top_k_segmentations(5, with_nan, max_length=2)


def test_default_max_length_follows_stride():
    assert default_max_length(1) == 200
    assert default_max_length(5) == 40
    assert default_max_length(3) == 67
    with pytest.raises(ValueError):
        default_max_length(0)
