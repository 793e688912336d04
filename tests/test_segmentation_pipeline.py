"""Segmentation without ground truth, per session: the additive DP scorer against a direct
computation of the additive energy, the candidates and their votes, determinism."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from features_synthetic import synthetic_session

from schemas.vocab import ACTIVITIES, AFFORDANCES, SUB_ACTIVITIES
from stages.activity.classifier import N_FEATURES, ActivityClassifier
from stages.crf.energy import compute_potentials
from stages.crf.graph import allowed_from_types
from stages.crf.synthetic import random_weights
from stages.detection.examples import session_graph
from stages.detection.model import DetectionModel
from stages.features.binning import fit_bins
from stages.features.frame import frame_quantities
from stages.features.prefix import AdditiveFeatures
from stages.features.segment import features_for_segments
from stages.segmentation.candidates import (
    SEGMENTATIONS,
    SegmentationParams,
    VoteWeights,
    choose_scorer_terms,
    choose_vote_weights,
    combine,
    labelled_candidates,
    segment_session,
    session_scorer,
    sub_activity_f1,
    vote_groups,
)
from stages.segmentation.dp import segmentation_score, top_k_segmentations
from stages.segmentation.scorer import LengthPrior, additive_scorer, fit_segment_cost
from stages.segments import expand_sampled_segments, labels_from_segments, validate_segmentation

N_FRAMES = 120
TRUE_SEGMENTS = ((1, 30), (31, 55), (56, 90), (91, 120))
OBJECTS = ((2.0, 0.5, 0.8), (2.5, -0.5, 0.9), (1.8, 0.0, 0.85))


@pytest.fixture(scope="module")
def frames():
    return frame_quantities(
        synthetic_session(n_frames=N_FRAMES, object_positions=OBJECTS, segments=TRUE_SEGMENTS, seed=4)
    )


@pytest.fixture(scope="module")
def model(frames) -> DetectionModel:
    """A detection model with random weights (training is not what these tests are about)."""
    features = features_for_segments(frames, TRUE_SEGMENTS)
    thresholds = fit_bins([features])
    rng = np.random.default_rng(5)
    weights = {
        name: random_weights(rng, session_graph(features, thresholds, additive).sizes, scale=0.3)
        for name, additive in (("full", False), ("additive", True))
    }
    return DetectionModel(
        thresholds=thresholds,
        weights=weights,
        activity=ActivityClassifier(rng.normal(size=(len(ACTIVITIES), N_FEATURES + 1))),
        activity_truth_trained=ActivityClassifier(rng.normal(size=(len(ACTIVITIES), N_FEATURES + 1))),
        sub_activity_frequency=np.ones(len(SUB_ACTIVITIES)),
        affordance_frequency=np.ones(len(AFFORDANCES)),
        activity_frequency=np.ones(len(ACTIVITIES)),
        training_sessions=("synthetic",),
        C=0.1,
        loss="hamming",
    )


def direct_additive_score(frames, model: DetectionModel, segments, sub_activities: np.ndarray) -> float:
    """The additive model's energy of the segments with these sub-activities, each object taking
    its best allowed affordance, without the object-object and temporal object terms, and with the
    temporal skeleton bits at their training means (bit j of each column: j / 10; the bias: 1)."""
    graph = session_graph(features_for_segments(frames, segments), model.thresholds, additive=True)
    n_columns = (graph.phi_ts.shape[1] - 1) // 10
    means = np.append(np.tile(np.arange(1, 11) / 10, n_columns), 1.0)
    graph = replace(graph, phi_ts=np.broadcast_to(means, graph.phi_ts.shape).copy())
    p = compute_potentials(graph, model.weights["additive"])
    allowed = allowed_from_types(graph).affordance  # (S, K, K1)
    s = np.arange(len(segments))
    per_object = np.where(allowed, p.node_o, -np.inf)[..., None] + p.pair_so  # (S, K, K1, K2)
    objects = per_object.max(axis=2)[s, :, sub_activities].sum()
    return float(
        p.node_s[s, sub_activities].sum() + objects + p.temp_s[s[:-1], sub_activities[:-1], sub_activities[1:]].sum()
    )


@pytest.mark.parametrize("stride", [1, 5])
def test_scorer_equals_direct_additive_energy(frames, model, stride) -> None:
    scorer = additive_scorer(
        AdditiveFeatures(frames),
        model.thresholds,
        model.weights["additive"],
        frames.object_types,
        boundary_stride=stride,
    )
    rng = np.random.default_rng(stride)
    for _ in range(3):
        n_segments = int(rng.integers(1, 6))
        cuts = np.sort(rng.choice(np.arange(2, scorer.n_positions + 1), size=n_segments - 1, replace=False))
        starts = np.concatenate([[1], cuts])
        positions = list(zip(starts, np.append(starts[1:] - 1, scorer.n_positions)))
        labels = rng.integers(0, len(SUB_ACTIVITIES), size=n_segments)
        frame_segments = expand_sampled_segments(positions, scorer.sampled_frames, N_FRAMES)
        assert segmentation_score(positions, labels, scorer) == pytest.approx(
            direct_additive_score(frames, model, frame_segments, labels), abs=1e-9
        )


def test_segment_cost_reaches_the_target_count(frames, model) -> None:
    """The count is a step function of the cost (it may jump past the target): the fitted cost is
    where it crosses the target, more segments just below it, at most the target just above."""
    scorer = session_scorer(frames, model, SegmentationParams())
    for target in (2, 5):
        cost = fit_segment_cost([scorer], [target])
        counts = []
        for c in (cost - 1e-3, cost + 1e-3):
            (best,) = top_k_segmentations(
                scorer.n_positions, scorer.with_segment_cost(c), max_length=scorer.max_length, top_k=1
            )
            counts.append(len(best.segments))
        assert counts[0] > target >= counts[1]


def test_candidates_and_votes_are_valid_segmentations(frames, model) -> None:
    params = SegmentationParams(n_moves=3)
    candidates = labelled_candidates(frames, model, params)
    groups = [c.group for c in candidates]
    assert groups[:2] == ["dp", "dp"] and groups.count("moves") >= 3 and "heuristic" in groups
    for c in candidates:
        validate_segmentation(c.segments, N_FRAMES)
        assert c.labels.shape == (len(c.segments), 1 + len(OBJECTS))
    results = segment_session(frames, model, params)
    assert tuple(results) == SEGMENTATIONS
    for result in results.values():
        validate_segmentation(result.segments, N_FRAMES)
        assert result.labels.shape == (len(result.segments), 1 + len(OBJECTS))
    # the DP result is the best DP candidate as the full model labels it
    assert results["dp"].segments == candidates[0].segments
    np.testing.assert_array_equal(results["dp"].labels, candidates[0].labels)


def test_each_distinct_segmentation_is_labelled_once(frames, model) -> None:
    cache: dict = {}
    candidates = labelled_candidates(frames, model, SegmentationParams(n_moves=6, temperature=0.05), cache)
    assert len(cache) == len({c.segments for c in candidates}) < len(candidates)  # a cold chain repeats its states
    for c in candidates:
        assert c.labels is cache[c.segments][0]


def test_segmentation_is_deterministic(frames, model) -> None:
    params = SegmentationParams(n_moves=3, seed=7)
    first, second = segment_session(frames, model, params), segment_session(frames, model, params)
    for name in SEGMENTATIONS:
        assert first[name].segments == second[name].segments
        np.testing.assert_array_equal(first[name].labels, second[name].labels)


def test_length_prior_penalises_each_segment_by_its_length(frames, model) -> None:
    scorer = session_scorer(frames, model, SegmentationParams())
    prior = LengthPrior(log_mean=np.log(30.0), log_std=0.5, weight=2.0, cost=1.5)
    shifted = scorer.with_prior(prior)
    lengths_frames = np.arange(1, scorer.max_length + 1) * scorer.boundary_stride
    expected = 1.5 + 2.0 * 0.5 * ((np.log(lengths_frames) - np.log(30.0)) / 0.5) ** 2
    finite = np.isfinite(scorer.table)
    np.testing.assert_allclose(
        scorer.table[finite] - shifted.table[finite],
        np.broadcast_to(expected[None, :, None], scorer.table.shape)[finite],
    )


def test_chosen_prior_is_learnt_from_the_training_lengths(frames, model) -> None:
    truth = synthetic_session(n_frames=N_FRAMES, object_positions=OBJECTS, segments=TRUE_SEGMENTS, seed=4).ground_truth
    params = choose_scorer_terms([(frames, truth)], [], model, SegmentationParams(), grid=((0.0, 0.5), (1.0, 0.0)))
    prior = params.prior
    logs = np.log([b - a + 1 for a, b in TRUE_SEGMENTS])
    assert (prior.log_mean, prior.log_std) == pytest.approx((logs.mean(), logs.std()))
    assert (prior.weight == 0.0) != (prior.cost == 0.0)  # one of the two grid points, scaled
    assert params.boundary is None and params.boundary_weight == 0.0  # no sessions to learn boundaries on


def test_boundary_evidence_is_learnt_on_the_other_sessions(frames, model) -> None:
    other_segments = ((1, 20), (21, 60), (61, 85), (86, 120))
    other = synthetic_session(n_frames=N_FRAMES, object_positions=OBJECTS, segments=other_segments, seed=9)
    truth = synthetic_session(n_frames=N_FRAMES, object_positions=OBJECTS, segments=TRUE_SEGMENTS, seed=4).ground_truth
    params = choose_scorer_terms(
        [(frames, truth)],
        [(frame_quantities(other), other.ground_truth)],
        model,
        SegmentationParams(),
        weights=(0.0, 1.0),
        grid=((1.0, 0.0),),
    )
    assert params.boundary is not None and params.boundary_weight in (0.0, 1.0)
    with_evidence = session_scorer(frames, model, replace(params, boundary_weight=1.0))
    without = session_scorer(frames, model, replace(params, boundary_weight=0.0))
    log_odds = params.boundary.log_odds(frames, without.sampled_frames - 1)
    # the first segment starts at no boundary; a segment starting at position 3 gets its log-odds
    np.testing.assert_allclose(
        with_evidence.table[:, 0] - without.table[:, 0],
        np.broadcast_to(np.r_[0.0, log_odds[1:]][:, None], without.table[:, 0].shape),
    )
    np.testing.assert_allclose(with_evidence.table[5, 2] - without.table[5, 2], log_odds[3])


def test_a_dp_best_outweighing_the_others_makes_the_moves_vote_its_labels(frames, model) -> None:
    candidates = labelled_candidates(frames, model, SegmentationParams(n_moves=3))
    others = sum(c.group in ("dp", "moves") for c in candidates) - 1
    results = combine(candidates, frames, VoteWeights(dp_best=others + 1.0))
    dp, voted = results["dp"], results["dp_moves"]
    np.testing.assert_array_equal(
        labels_from_segments(voted.segments, voted.labels, N_FRAMES),
        labels_from_segments(dp.segments, dp.labels, N_FRAMES),
    )
    plain = combine(candidates, frames)
    assert plain["heuristic"].segments == results["heuristic"].segments  # equal weights within a group change nothing


def test_the_heuristics_share_the_chosen_fraction_of_the_combined_vote(frames, model) -> None:
    candidates = labelled_candidates(frames, model, SegmentationParams(n_moves=3))
    for votes in (VoteWeights(), VoteWeights(dp_best=4.0, heuristic_share=0.25)):
        groups = vote_groups(candidates, votes)
        members, weights = groups["combined"]
        assert members[0] is candidates[0] and weights[0] == votes.dp_best
        heuristic = sum(w for c, w in zip(members, weights) if c.group == "heuristic")
        assert heuristic == pytest.approx(votes.heuristic_share * sum(groups["dp_moves"][1]))
        assert sum(groups["dp_moves"][1]) == votes.dp_best + len(groups["dp_moves"][0]) - 1


def test_vote_weights_are_the_best_on_the_training_sessions(frames, model) -> None:
    truth = synthetic_session(n_frames=N_FRAMES, object_positions=OBJECTS, segments=TRUE_SEGMENTS, seed=4).ground_truth
    params = SegmentationParams(n_moves=3)
    grid, temperatures = (1.0, 4.0, 16.0), (0.05, 3.0)
    fitted = choose_vote_weights(
        [(frames, truth)], model, params, dp_best_votes=grid, heuristic_shares=grid, temperatures=temperatures
    )
    chosen = fitted.votes
    candidates = {t: labelled_candidates(frames, model, replace(params, temperature=t)) for t in temperatures}

    def f1(votes: VoteWeights, result: str, temperature: float = fitted.temperature) -> float:
        return sub_activity_f1([combine(candidates[temperature], frames, votes)[result]], [truth])

    assert fitted.temperature in temperatures and chosen.dp_best in grid and chosen.heuristic_share in grid
    best_moves = f1(VoteWeights(dp_best=chosen.dp_best), "dp_moves")
    assert all(best_moves >= f1(VoteWeights(dp_best=v), "dp_moves", t) for v in grid for t in temperatures)
    assert all(f1(chosen, "combined") >= f1(VoteWeights(chosen.dp_best, v), "combined") for v in grid)
