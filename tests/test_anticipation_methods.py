"""The five methods: well-formed distinct hypotheses that never hold null, chance's distinct
draws, the beam's chains, and ATCRF-discrete's energy against the CRF energy of the past graph
explicitly augmented with repeated-last-frame future segments."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stages.anticipation.augmented import FutureEnergy, repeat_last_frame
from stages.anticipation.hypotheses import NULL_SUB_ACTIVITY
from stages.anticipation.methods import (
    CURRENT_LABELS,
    METHODS,
    Chain,
    Proposal,
    anticipate,
    current_label_terms,
    current_labels,
)
from stages.anticipation.observe import observe
from stages.anticipation.proposal import weighted_median
from stages.features.stride import SampledSegments
from tests.anticipation_data import TEST, augmented_energy, fold_models, fold_motion, simulated_session


@pytest.fixture(scope="module")
def setting():
    detection, model = fold_models()
    session = simulated_session(*TEST[1])
    pasts = [
        observe(session, t, seg, detection, model.stride) for t in (60, 200) for seg in ("ground_truth", "heuristic")
    ]
    return detection, model, pasts


@pytest.mark.parametrize("method", METHODS)
def test_hypotheses_are_distinct_ordered_and_never_null(setting, method) -> None:
    detection, model, pasts = setting
    for past in pasts:
        rng = np.random.default_rng(0)
        found = anticipate(method, past, model, detection, [14, 42, 140], rng, n_hypotheses=6, motion=fold_motion())
        for n, hypotheses in zip([14, 42, 140], found):
            assert 1 <= len(hypotheses) <= 6
            assert abs(sum(h.weight for h in hypotheses) - 1) < 1e-12
            keys = {h.sub_activity.tobytes() + h.affordance.tobytes() for h in hypotheses}
            assert len(keys) == len(hypotheses)
            for h in hypotheses:
                assert h.sub_activity.shape == (n,) and h.affordance.shape == (n, past.n_objects)
                assert (h.sub_activity != NULL_SUB_ACTIVITY).all()


def test_chance_top3_are_three_distinct_uniform_draws(setting) -> None:
    detection, model, pasts = setting
    draws = []
    for seed in range(40):
        (hypotheses,) = anticipate("chance", pasts[0], model, detection, [5], np.random.default_rng(seed))
        top = [int(h.sub_activity[0]) for h in hypotheses[:3]]
        assert len(set(top)) == 3 and all(h.weight == pytest.approx(1 / 9) for h in hypotheses)
        draws += top
    assert set(draws) == set(range(10)) - {NULL_SUB_ACTIVITY}


def test_weighted_median_and_chain_frames() -> None:
    assert weighted_median(np.array([0.2, 0.2, 0.6]), np.array([1, 2, 3])) == 3
    assert weighted_median(np.array([0.3, 0.4, 0.3]), np.array([1, 2, 3])) == 2
    assert weighted_median(np.array([2.0, 0.0, 1.0]), np.array([5, 6, 7])) == 5
    chain = Chain(0, 2, (4, 6), ((1, 2), (3, 4)), (1, 5), 0.5)
    sub, aff = chain.frames(np.array([7, 8]), 5)
    assert sub.tolist() == [0, 0, 4, 6, 6] and aff.tolist() == [[7, 8], [7, 8], [1, 2], [3, 4], [3, 4]]


def test_the_beam_covers_the_horizon_best_first(setting) -> None:
    detection, model, pasts = setting
    past = pasts[0]
    currents = current_labels(past, detection, model.temperature, ended=False)
    chains = Proposal(past, model, order=2).chains(past, 140, currents, ended=False)
    assert all(c.covered() >= 140 for c in chains)
    assert {c.current for c in chains} == {s for s, _ in currents}
    probabilities = [c.probability for c in chains]
    assert probabilities == sorted(probabilities, reverse=True)
    map_label = int(past.labels.sub_activity[-1])
    ended = Proposal(past, model, order=1).chains(past, 1, [(map_label, 1.0)], ended=True)
    assert all(c.current == map_label and c.remaining == 0 and len(c.subs) == 1 for c in ended)
    assert len({c.subs for c in ended}) == len(ended) == 4


def test_the_current_segment_starts_from_its_likely_labels(setting) -> None:
    """The CRF's MAP label first, then the next most likely given the rest of the past; never
    null; probabilities from the energy terms the label enters; an ended segment keeps its MAP."""
    detection, model, pasts = setting
    for past in pasts:
        map_label = int(past.labels.sub_activity[-1])
        assert current_labels(past, detection, model.temperature, ended=True) == [(map_label, 1.0)]
        if map_label == NULL_SUB_ACTIVITY:
            continue
        found = current_labels(past, detection, model.temperature, ended=False)
        labels, probabilities = [s for s, _ in found], np.array([p for _, p in found])
        assert len(found) == CURRENT_LABELS and labels[0] == map_label and NULL_SUB_ACTIVITY not in labels
        assert (np.diff(probabilities) <= 0).all() and probabilities.sum() <= 1 + 1e-12
        terms = current_label_terms(past, detection)
        assert np.allclose(
            np.log(probabilities[1:] / probabilities[0]), (terms[labels[1:]] - terms[map_label]) / model.temperature
        )
        # at 1 s the current segment's alternatives are different futures from the first frame on
        (hypotheses,) = anticipate("co_occurrence", past, model, detection, [14], np.random.default_rng(0))
        assert {int(h.sub_activity[0]) for h in hypotheses[:3]} == set(labels)


def test_future_energy_is_the_augmented_crf_energy(setting) -> None:
    """The future's energy plus the current label's terms is the whole augmented graph's energy,
    up to the past's own terms: the same constant for every future, whatever its current label."""
    detection, model, pasts = setting
    past = pasts[2]  # ground truth at 200: several segments
    t = past.observed_until
    weights = detection.weights["full"]
    chains = [
        Chain(int(past.labels.sub_activity[-1]), 3, (1, 6), ((0, 1) * 3, (1, 8) * 3), (10, 20), 1.0),
        Chain(4, 0, (2,), ((3, 0) * 3,), (33,), 1.0),
        Chain(7, 12, (5, 7, 1), ((1,) * 6, (2,) * 6, (0,) * 6), (4, 4, 9), 1.0),
    ]
    k = past.n_objects
    chains = [replace(c, affs=tuple(a[:k] for a in c.affs)) for c in chains]
    future = FutureEnergy(past, detection.thresholds, weights)
    starts = np.array([t + 1 + c.remaining for c in chains])
    lengths = np.array([c.lengths[0] for c in chains])
    potentials = future.potentials(future.first_middles(starts, lengths))
    got = future.energies(
        np.arange(3), [c.current for c in chains], [c.subs for c in chains], [c.affs for c in chains], potentials
    )
    got = got + current_label_terms(past, detection)[[c.current for c in chains]]
    frames = repeat_last_frame(past.frames, 40)
    expected = [augmented_energy(past, detection, frames, c) for c in chains]
    assert np.allclose(np.diff(got), np.diff(expected))
    assert (
        future.origin + future.current_middle
        == SampledSegments.of(past.starts[-1:], np.array([t]), past.features.stride).middles[0]
    )


def test_atcrf_discrete_at_infinite_temperature_is_markov(setting) -> None:
    detection, model, pasts = setting
    hot = replace(model, temperature=float("inf"))
    rng = np.random.default_rng(0)
    markov = anticipate("markov", pasts[1], hot, detection, [140], rng)[0]
    atcrf = anticipate("atcrf_discrete", pasts[1], hot, detection, [140], rng)[0]
    assert [h.sub_activity.tolist() for h in markov] == [h.sub_activity.tolist() for h in atcrf]
    assert [h.weight for h in markov] == pytest.approx([h.weight for h in atcrf])
    cold = anticipate("atcrf_discrete", pasts[1], model, detection, [140], rng)[0]
    assert [h.weight for h in cold] != pytest.approx(
        [h.weight for h in anticipate("markov", pasts[1], model, detection, [140], rng)[0]]
    )
