"""Random segment graphs, weights and labelled training sets, for tests and benchmarks of the CRF.

Shapes follow CAD-120 (FEATURES_SPEC 5.3 sizes by default); the values are random binary features,
so these exercise inference and learning, not the science. Every function takes an explicit
numpy Generator, so the same seed gives the same data.
"""

from __future__ import annotations

import numpy as np

from schemas.vocab import OBJECT_TYPES
from stages.crf.energy import Weights
from stages.crf.graph import K_AFFORDANCES as K1
from stages.crf.graph import K_SUB_ACTIVITIES as K2
from stages.crf.graph import AllowedLabels, FeatureSizes, Labels, SegmentGraph, allowed_from_types

# Objects per video in CAD-120 (CAD120.md): 1 in 36 videos, 2 in 52, 3 in 24, 4 in 10, 5 in 4.
CAD120_OBJECT_SHARES = (36 / 126, 52 / 126, 24 / 126, 10 / 126, 4 / 126)
CAD120_SIZES = FeatureSizes(
    object=180, skeleton=580, object_object=200, skeleton_object=300, temporal_object=40, temporal_skeleton=140
)


def random_object_count(rng: np.random.Generator, object_shares: tuple[float, ...] = CAD120_OBJECT_SHARES) -> int:
    shares = np.asarray(object_shares, dtype=float)
    return int(rng.choice(np.arange(1, shares.size + 1), p=shares / shares.sum()))


def random_object_types(rng: np.random.Generator, n_objects: int) -> tuple[str, ...]:
    return tuple(str(t) for t in rng.choice(OBJECT_TYPES, size=n_objects))


def random_graph(
    rng: np.random.Generator,
    n_segments: int,
    object_types: tuple[str, ...],
    sizes: FeatureSizes = CAD120_SIZES,
    density: float = 0.3,
) -> SegmentGraph:
    """A graph with independent binary (uint8) features, each 1 with probability `density`."""
    s, k = n_segments, len(object_types)

    def bits(*shape: int) -> np.ndarray:
        return (rng.random(shape) < density).astype(np.uint8)

    return SegmentGraph(
        phi_o=bits(s, k, sizes.object),
        phi_s=bits(s, sizes.skeleton),
        phi_oo=bits(s, k, k, sizes.object_object),
        phi_so=bits(s, k, sizes.skeleton_object),
        phi_to=bits(s - 1, k, sizes.temporal_object),
        phi_ts=bits(s - 1, sizes.temporal_skeleton),
        object_types=object_types,
    )


def random_weights(rng: np.random.Generator, sizes: FeatureSizes, scale: float = 1.0) -> Weights:
    return Weights.from_flat(rng.normal(scale=scale, size=Weights.dimension(sizes)), sizes)


def random_allowed(rng: np.random.Generator, graph: SegmentGraph, max_labels: int) -> AllowedLabels:
    """Type restriction, further cut per node to at most `max_labels` random allowed labels."""
    base = allowed_from_types(graph)

    def cut(mask: np.ndarray) -> np.ndarray:
        out = np.zeros_like(mask)
        for index in np.ndindex(mask.shape[:-1]):
            choices = np.flatnonzero(mask[index])
            keep = rng.choice(choices, size=min(max_labels, choices.size), replace=False)
            out[index + (keep,)] = True
        return out

    return AllowedLabels(cut(base.sub_activity), cut(base.affordance))


def random_labels(rng: np.random.Generator, allowed: AllowedLabels) -> Labels:
    """A labeling drawn uniformly among the allowed labels of each node."""

    def draw(mask: np.ndarray) -> np.ndarray:
        out = np.empty(mask.shape[:-1], dtype=np.int64)
        for index in np.ndindex(mask.shape[:-1]):
            out[index] = rng.choice(np.flatnonzero(mask[index]))
        return out

    return Labels(draw(allowed.sub_activity), draw(allowed.affordance))


def label_revealing_dataset(
    rng: np.random.Generator,
    n_sessions: int,
    n_segments: int,
    object_shares: tuple[float, ...] = CAD120_OBJECT_SHARES,
    sizes: FeatureSizes = CAD120_SIZES,
    noise: float = 0.0,
) -> list[tuple[SegmentGraph, Labels, AllowedLabels]]:
    """Sessions whose node features reveal the true labels: the first K1 (objects) or K2 (skeleton)
    bits are the one-hot true label, each bit flipped with probability `noise`; the other bits are random.

    `object_shares[i]` is the probability of a session with i + 1 objects. noise = 0 gives a separable problem
    (the unary weights alone can label every node); noise > 0 a noisy, non-separable one.
    """
    sessions = []
    for _ in range(n_sessions):
        types = random_object_types(rng, random_object_count(rng, object_shares))
        graph = random_graph(rng, n_segments, types, sizes)
        allowed = allowed_from_types(graph)
        labels = random_labels(rng, allowed)
        phi_o, phi_s = graph.phi_o.copy(), graph.phi_s.copy()
        phi_o[..., :K1] = np.eye(K1, dtype=np.uint8)[labels.affordance] ^ (rng.random(phi_o[..., :K1].shape) < noise)
        phi_s[..., :K2] = np.eye(K2, dtype=np.uint8)[labels.sub_activity] ^ (rng.random(phi_s[..., :K2].shape) < noise)
        graph = SegmentGraph(phi_o, phi_s, graph.phi_oo, graph.phi_so, graph.phi_to, graph.phi_ts, types)
        sessions.append((graph, labels, allowed))
    return sessions
