"""The energy w . Psi(x, y) against a direct sum of node and edge terms, and the flat weight layout."""

from __future__ import annotations

import numpy as np
import pytest

from stages.crf.energy import Weights, compute_potentials, energy, joint_feature
from stages.crf.graph import FeatureSizes, SegmentGraph, allowed_from_types
from stages.crf.synthetic import random_graph, random_labels, random_object_types, random_weights

SIZES = FeatureSizes(4, 5, 6, 3, 2, 7)


def direct_energy(graph: SegmentGraph, w: Weights, sub: np.ndarray, aff: np.ndarray) -> float:
    """Eq. 5 written out node by node and edge by edge."""
    total = 0.0
    s, k = graph.n_segments, graph.n_objects
    for t in range(s):
        total += w.s[sub[t]] @ graph.phi_s[t]
        for i in range(k):
            total += w.o[aff[t, i]] @ graph.phi_o[t, i]
            total += w.so[aff[t, i], sub[t]] @ graph.phi_so[t, i]
            for j in range(k):
                if i != j:
                    total += w.oo[aff[t, i], aff[t, j]] @ graph.phi_oo[t, i, j]
        if t + 1 < s:
            total += w.ts[sub[t], sub[t + 1]] @ graph.phi_ts[t]
            for i in range(k):
                total += w.to[aff[t, i], aff[t + 1, i]] @ graph.phi_to[t, i]
    return float(total)


@pytest.mark.parametrize("seed", range(10))
def test_energy_from_psi_equals_sum_of_node_and_edge_terms(seed):
    rng = np.random.default_rng(seed)
    graph = random_graph(rng, int(rng.integers(1, 5)), random_object_types(rng, int(rng.integers(0, 4))), SIZES)
    weights = random_weights(rng, SIZES)
    labels = random_labels(rng, allowed_from_types(graph))
    expected = direct_energy(graph, weights, labels.sub_activity, labels.affordance)
    assert energy(graph, weights, labels) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert compute_potentials(graph, weights).score(labels) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_flat_layout_matches_the_original_weight_stacking():
    """FEATURES_SPEC 5.3: class (pair) outer, feature inner, blocks o, s, oo, so, to, ts."""
    weights = Weights.from_flat(np.arange(Weights.dimension(SIZES), dtype=float), SIZES)
    fo, fs, foo, fso, fot = (
        SIZES.object,
        SIZES.skeleton,
        SIZES.object_object,
        SIZES.skeleton_object,
        SIZES.temporal_object,
    )
    k1, k2 = 12, 10
    assert weights.o[3, 2] == 3 * fo + 2
    assert weights.s[4, 1] == k1 * fo + 4 * fs + 1
    oo_start = k1 * fo + k2 * fs
    assert weights.oo[5, 7, 2] == oo_start + (5 * k1 + 7) * foo + 2
    so_start = oo_start + k1 * k1 * foo
    assert weights.so[11, 9, 1] == so_start + (11 * k2 + 9) * fso + 1
    to_start = so_start + k1 * k2 * fso
    assert weights.to[1, 2, 1] == to_start + (1 * k1 + 2) * fot + 1
    assert weights.ts[9, 9, 6] == Weights.dimension(SIZES) - 1
    np.testing.assert_array_equal(Weights.from_flat(weights.flat(), SIZES).flat(), weights.flat())


def test_cad120_dimension_is_the_original_92520():
    assert Weights.dimension(FeatureSizes(180, 580, 200, 300, 40, 140)) == 92520


def test_psi_of_one_object_node_sits_in_its_class_block():
    rng = np.random.default_rng(3)
    graph = random_graph(rng, 1, ("cup",), SIZES)
    labels = random_labels(rng, allowed_from_types(graph))
    psi = Weights.from_flat(joint_feature(graph, labels), SIZES)
    np.testing.assert_array_equal(psi.o[labels.affordance[0, 0]], graph.phi_o[0, 0])
    assert psi.o.sum() == graph.phi_o.sum()
    assert not psi.to.any() and not psi.ts.any() and not psi.oo.any()


def test_malformed_graph_is_refused_with_the_array_named():
    rng = np.random.default_rng(4)
    graph = random_graph(rng, 3, ("cup", "box"), SIZES)
    with pytest.raises(ValueError, match="phi_to"):
        SegmentGraph(
            graph.phi_o, graph.phi_s, graph.phi_oo, graph.phi_so, graph.phi_to[:1], graph.phi_ts, graph.object_types
        )
