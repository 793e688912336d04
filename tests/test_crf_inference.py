"""Both exact inference backends against brute-force enumeration and against each other."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from stages.crf.energy import Weights, compute_potentials
from stages.crf.graph import AllowedLabels, FeatureSizes, Labels, SegmentGraph, allowed_from_types
from stages.crf.inference import choose_backend, infer, predict
from stages.crf.inference_chain import infer_chain, segment_state_counts
from stages.crf.inference_mip import infer_mip
from stages.crf.learning import loss_unaries
from stages.crf.synthetic import random_allowed, random_graph, random_labels, random_object_types, random_weights

TINY = FeatureSizes(3, 3, 3, 3, 3, 3)


def labelings(allowed: AllowedLabels):
    """Every allowed complete labeling."""
    s, k = allowed.affordance.shape[:2]
    nodes = [np.flatnonzero(allowed.sub_activity[t]) for t in range(s)]
    nodes += [np.flatnonzero(allowed.affordance[t, i]) for t in range(s) for i in range(k)]
    for choice in itertools.product(*nodes):
        yield Labels(np.array(choice[:s]), np.array(choice[s:], dtype=np.int64).reshape(s, k))


def brute_force(potentials, allowed: AllowedLabels) -> float:
    """The best energy over every allowed labeling, by enumeration."""
    return max(potentials.score(labels) for labels in labelings(allowed))


def loop_energy(graph: SegmentGraph, weights: Weights, labels: Labels) -> float:
    """w . Psi(x, y) term by term (paper Eq. 5), from the features and weights alone: no
    potentials, no joint feature vector."""
    sub, aff = labels.sub_activity, labels.affordance
    s, k = aff.shape
    total = 0.0
    for t in range(s):
        total += weights.s[sub[t]] @ graph.phi_s[t]
        for i in range(k):
            total += weights.o[aff[t, i]] @ graph.phi_o[t, i]
            total += weights.so[aff[t, i], sub[t]] @ graph.phi_so[t, i]
            for j in range(k):
                if j != i:
                    total += weights.oo[aff[t, i], aff[t, j]] @ graph.phi_oo[t, i, j]
            if t + 1 < s:
                total += weights.to[aff[t, i], aff[t + 1, i]] @ graph.phi_to[t, i]
        if t + 1 < s:
            total += weights.ts[sub[t], sub[t + 1]] @ graph.phi_ts[t]
    return float(total)


def random_problem(seed: int, n_segments: int, n_objects: int, max_labels: int):
    graph, weights, allowed = random_model(seed, n_segments, n_objects, max_labels)
    return compute_potentials(graph, weights), allowed


def random_model(seed: int, n_segments: int, n_objects: int, max_labels: int):
    rng = np.random.default_rng(seed)
    graph = random_graph(rng, n_segments, random_object_types(rng, n_objects), TINY, density=0.5)
    return graph, random_weights(rng, TINY), random_allowed(rng, graph, max_labels)


@pytest.mark.parametrize("seed", range(50))
def test_both_backends_find_the_brute_force_map_of_the_energy(seed):
    """The MAP labeling by enumeration under an energy computed term by term from the features
    and weights, so that an error in the potentials, their score or either backend shows."""
    rng = np.random.default_rng(1000 + seed)
    graph, weights, allowed = random_model(seed, int(rng.integers(1, 4)), int(rng.integers(0, 3)), max_labels=2)
    scored = [(loop_energy(graph, weights, y), y) for y in labelings(allowed)]
    best_energy, best = max(scored, key=lambda pair: pair[0])
    runner_up = max((e for e, _ in scored if e < best_energy - 1e-9), default=-np.inf)
    assert best_energy - runner_up > 1e-3  # a unique MAP: random continuous weights
    potentials = compute_potentials(graph, weights)
    chain_labels, chain_energy = infer_chain(potentials, allowed)
    mip = infer_mip(potentials, allowed)
    assert mip.optimal
    for labels in (chain_labels, mip.labels):
        np.testing.assert_array_equal(labels.sub_activity, best.sub_activity)
        np.testing.assert_array_equal(labels.affordance, best.affordance)
    assert chain_energy == pytest.approx(best_energy, abs=1e-9)
    assert mip.energy == pytest.approx(best_energy, abs=1e-4)  # the MIP optimises potentials rounded at 1e-6


@pytest.mark.parametrize("seed", range(50))
def test_backends_agree_on_larger_graphs(seed):
    rng = np.random.default_rng(2000 + seed)
    potentials, allowed = random_problem(seed, int(rng.integers(3, 6)), int(rng.integers(1, 4)), max_labels=3)
    chain_labels, chain_energy = infer_chain(potentials, allowed)
    mip = infer_mip(potentials, allowed)
    assert mip.optimal
    assert mip.energy == pytest.approx(chain_energy, abs=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(5))
def test_backends_agree_on_cad120_sized_graphs(seed):
    rng = np.random.default_rng(3000 + seed)
    graph = random_graph(rng, 6, random_object_types(rng, int(rng.integers(1, 4))))
    potentials = compute_potentials(graph, random_weights(rng, graph.sizes, scale=0.05))
    allowed = allowed_from_types(graph)
    chain_labels, chain_energy = infer_chain(potentials, allowed)
    mip = infer_mip(potentials, allowed)
    assert mip.energy == pytest.approx(chain_energy, abs=1e-3)


def test_mip_without_marginal_constraints_is_the_same_optimum():
    potentials, allowed = random_problem(7, 3, 2, max_labels=3)
    tight = infer_mip(potentials, allowed, marginal_constraints=True)
    paper = infer_mip(potentials, allowed, marginal_constraints=False)
    assert paper.energy == pytest.approx(tight.energy, abs=1e-4)


def test_observed_labels_are_kept_and_the_rest_is_optimal():
    rng = np.random.default_rng(5)
    graph = random_graph(rng, 3, ("cup", "bowl"), TINY)
    weights = random_weights(rng, TINY)
    allowed = allowed_from_types(graph)
    observed_full = random_labels(rng, allowed)
    partial = Labels(
        np.where(np.arange(3) < 2, observed_full.sub_activity, -1),
        np.where(np.arange(3)[:, None] < 2, observed_full.affordance, -1),
    )
    result = predict(graph, weights, observed=partial)
    np.testing.assert_array_equal(result.labels.sub_activity[:2], observed_full.sub_activity[:2])
    np.testing.assert_array_equal(result.labels.affordance[:2], observed_full.affordance[:2])
    assert result.energy == pytest.approx(brute_force(compute_potentials(graph, weights), allowed.fixed(partial)))


def test_fixing_a_disallowed_label_is_refused():
    rng = np.random.default_rng(6)
    graph = random_graph(rng, 2, ("remote",), TINY)
    allowed = allowed_from_types(graph)
    drinkable = 6
    with pytest.raises(ValueError, match="not allowed"):
        allowed.fixed(Labels(np.array([-1, -1]), np.array([[drinkable], [-1]])))


def test_type_restriction_is_respected():
    rng = np.random.default_rng(8)
    graph = random_graph(rng, 3, ("remote", "medcinebox"), TINY)
    weights = random_weights(rng, TINY)
    result = predict(graph, weights)
    assert allowed_from_types(graph).allows(result.labels)


def test_backend_choice_follows_the_state_count_and_is_reported():
    potentials, allowed = random_problem(9, 2, 2, max_labels=3)
    largest = int(segment_state_counts(allowed).max())
    assert choose_backend(allowed, max_chain_states=largest) == "chain"
    assert choose_backend(allowed, max_chain_states=largest - 1) == "mip"
    chain = infer(potentials, allowed, max_chain_states=largest)
    mip = infer(potentials, allowed, max_chain_states=largest - 1)
    assert (chain.backend, mip.backend) == ("chain", "mip")
    assert mip.model_build_seconds > 0 and mip.solve_seconds > 0
    assert mip.energy == pytest.approx(chain.energy, abs=1e-4)


def test_additive_unary_terms_change_the_optimum():
    potentials, allowed = random_problem(10, 3, 1, max_labels=3)
    bonus = np.zeros(potentials.node_s.shape)
    target = np.array([np.flatnonzero(allowed.sub_activity[t])[-1] for t in range(3)])
    bonus[np.arange(3), target] = 1e6
    after, _ = infer_chain(potentials.plus_unary(sub_activity=bonus), allowed)
    np.testing.assert_array_equal(after.sub_activity, target)


@pytest.mark.parametrize("loss", ["hamming", "segment_normalised"])
def test_loss_augmented_inference_finds_the_brute_force_most_violated_labeling(loss):
    potentials, allowed = random_problem(12, 3, 2, max_labels=3)
    truth = Labels(
        np.array([np.flatnonzero(m)[-1] for m in allowed.sub_activity]),
        np.array([[np.flatnonzero(m)[-1] for m in row] for row in allowed.affordance]),
    )
    augmented = potentials.plus_unary(*loss_unaries(truth, loss))
    _, value = infer_chain(augmented, allowed)
    assert value == pytest.approx(brute_force(augmented, allowed), abs=1e-9)
