"""The ATCRF energy (paper Eq. 5): E(y) = w . Psi(x, y), higher is better.

Weights are six blocks with the class (or class pair) as the outer index and the binned feature as
the inner one (FEATURES_SPEC 5.3), so the flat vector is the blocks' C-order concatenation:

    W_o (K1, Fo) | W_s (K2, Fs) | W_oo (K1, K1, Foo) [label of o1, label of o2]
    | W_so (K1, K2, Fso) [affordance, sub-activity] | W_to (K1, K1, Fot) [earlier, later] | W_ts (K2, K2, Fst)

`joint_feature` gives Psi(x, y) in the same layout (for learning); `compute_potentials` turns the
features and weights into per-node and per-edge score tables (for inference), and
`Potentials.score` sums them for one labeling, which equals w . Psi(x, y).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from stages.crf.graph import K_AFFORDANCES as K1
from stages.crf.graph import K_SUB_ACTIVITIES as K2
from stages.crf.graph import FeatureSizes, Labels, SegmentGraph


@dataclass(frozen=True)
class Weights:
    """The six weight blocks (see module docstring)."""

    o: np.ndarray  # (K1, Fo)
    s: np.ndarray  # (K2, Fs)
    oo: np.ndarray  # (K1, K1, Foo)
    so: np.ndarray  # (K1, K2, Fso)
    to: np.ndarray  # (K1, K1, Fot)
    ts: np.ndarray  # (K2, K2, Fst)

    @staticmethod
    def block_shapes(sizes: FeatureSizes) -> dict[str, tuple[int, ...]]:
        return {
            "o": (K1, sizes.object),
            "s": (K2, sizes.skeleton),
            "oo": (K1, K1, sizes.object_object),
            "so": (K1, K2, sizes.skeleton_object),
            "to": (K1, K1, sizes.temporal_object),
            "ts": (K2, K2, sizes.temporal_skeleton),
        }

    @classmethod
    def dimension(cls, sizes: FeatureSizes) -> int:
        return sum(int(np.prod(shape)) for shape in cls.block_shapes(sizes).values())

    @classmethod
    def from_flat(cls, w: np.ndarray, sizes: FeatureSizes) -> Weights:
        w = np.asarray(w, dtype=np.float64)
        if w.shape != (cls.dimension(sizes),):
            raise ValueError(f"Weights.from_flat: length {w.shape}, expected ({cls.dimension(sizes)},) for {sizes}")
        blocks, start = {}, 0
        for name, shape in cls.block_shapes(sizes).items():
            stop = start + int(np.prod(shape))
            blocks[name] = w[start:stop].reshape(shape)
            start = stop
        return cls(**blocks)

    @classmethod
    def zeros(cls, sizes: FeatureSizes) -> Weights:
        return cls.from_flat(np.zeros(cls.dimension(sizes)), sizes)

    @property
    def sizes(self) -> FeatureSizes:
        return FeatureSizes(
            *(
                self.o.shape[-1],
                self.s.shape[-1],
                self.oo.shape[-1],
                self.so.shape[-1],
                self.to.shape[-1],
                self.ts.shape[-1],
            )
        )

    def flat(self) -> np.ndarray:
        return np.concatenate([getattr(self, f.name).ravel() for f in fields(self)])


def _as_float(features: np.ndarray) -> np.ndarray:
    """Binned features may arrive as bool or uint8; the algebra runs in float64."""
    return np.asarray(features, dtype=np.float64)


def _rows(features: np.ndarray) -> np.ndarray:
    """Feature vectors as the rows of a float (N, F) matrix."""
    return _as_float(features).reshape(-1, features.shape[-1])


def _pair_index(first: np.ndarray, second: np.ndarray, n_second: int) -> np.ndarray:
    return first * n_second + second


def _class_sums(classes: np.ndarray, features: np.ndarray, n_classes: int) -> np.ndarray:
    """(n_classes, F): the sum of the feature rows per class; `classes` (N,), `features` (N, F).

    Sorted segment sums (reduceat) rather than a one-hot matrix product: exact for binary features,
    in a fixed order, and several times faster for these small, wide blocks.
    """
    out = np.zeros((n_classes, features.shape[1]))
    if classes.size:
        order = np.argsort(classes, kind="stable")
        ordered = classes[order]
        starts = np.flatnonzero(np.r_[True, ordered[1:] != ordered[:-1]])
        out[ordered[starts]] = np.add.reduceat(features[order], starts, axis=0)
    return out


BLOCK_CLASSES = (K1, K2, K1 * K1, K1 * K2, K1 * K1, K2 * K2)  # classes (labels or label pairs) of the six blocks


def feature_rows(graph: SegmentGraph) -> tuple[np.ndarray, ...]:
    """The feature vectors of the six blocks as float (N, F) matrices, in the row order of `label_classes`
    (object-object: the ordered pairs i != j only)."""
    k = graph.n_objects
    i, j = np.nonzero(~np.eye(k, dtype=bool))
    return tuple(
        _rows(phi)
        for phi in (graph.phi_o, graph.phi_s, graph.phi_oo[:, i, j], graph.phi_so, graph.phi_to, graph.phi_ts)
    )


def label_classes(graph: SegmentGraph, labels: Labels) -> tuple[np.ndarray, ...]:
    """Per block, the class index (label or label pair) of each row of `feature_rows`; every node must be labelled."""
    s, k = graph.n_segments, graph.n_objects
    sub, aff = labels.sub_activity, labels.affordance
    if sub.shape != (s,) or aff.shape != (s, k) or (sub < 0).any() or (aff < 0).any():
        raise ValueError(f"joint_feature: need a complete labeling of shape ({s},) and ({s}, {k})")
    i, j = np.nonzero(~np.eye(k, dtype=bool))
    return (
        aff.ravel(),
        sub,
        _pair_index(aff[:, i], aff[:, j], K1).ravel(),
        _pair_index(aff, np.repeat(sub[:, None], k, axis=1), K2).ravel(),
        _pair_index(aff[:-1], aff[1:], K1).ravel(),
        _pair_index(sub[:-1], sub[1:], K2),
    )


def summed_joint_feature(rows: tuple[np.ndarray, ...], classes: tuple[np.ndarray, ...]) -> np.ndarray:
    """Psi in the `Weights.flat()` layout from the blocks' feature rows and the rows' classes; rows (and
    classes) of several graphs stacked give the sum of their Psi in one pass (exact: binary features)."""
    return np.concatenate([_class_sums(c, r, n).ravel() for r, c, n in zip(rows, classes, BLOCK_CLASSES)])


def joint_feature(graph: SegmentGraph, labels: Labels) -> np.ndarray:
    """Psi(x, y) as one flat vector in the `Weights.flat()` layout; every node must be labelled."""
    return summed_joint_feature(feature_rows(graph), label_classes(graph, labels))


@dataclass(frozen=True)
class Potentials:
    """Score tables of one graph under one weight vector (plus any additive unary terms).

    node_o (S, K, K1), node_s (S, K2), pair_oo (S, K, K, K1, K1) [t, i, j, label i, label j] with a zero
    diagonal i == j, pair_so (S, K, K1, K2) [t, i, affordance, sub-activity],
    temp_o (S-1, K, K1, K1) [t, i, label at t, label at t+1], temp_s (S-1, K2, K2).
    """

    node_o: np.ndarray
    node_s: np.ndarray
    pair_oo: np.ndarray
    pair_so: np.ndarray
    temp_o: np.ndarray
    temp_s: np.ndarray

    @property
    def n_segments(self) -> int:
        return int(self.node_s.shape[0])

    @property
    def n_objects(self) -> int:
        return int(self.node_o.shape[1])

    def plus_unary(self, sub_activity: np.ndarray | None = None, affordance: np.ndarray | None = None) -> Potentials:
        """These potentials with additive node terms: `sub_activity` (S, K2), `affordance` (S, K, K1)
        (e.g. the Hamming loss for loss-augmented inference)."""
        node_s = self.node_s if sub_activity is None else self.node_s + sub_activity
        node_o = self.node_o if affordance is None else self.node_o + affordance
        return Potentials(node_o, node_s, self.pair_oo, self.pair_so, self.temp_o, self.temp_s)

    def score(self, labels: Labels) -> float:
        """The energy of a complete labeling: the sum of its node and edge terms."""
        sub, aff = labels.sub_activity, labels.affordance
        s, k = aff.shape
        seg = np.arange(s)[:, None]
        obj = np.arange(k)[None, :]
        total = self.node_s[np.arange(s), sub].sum() + self.node_o[seg, obj, aff].sum()
        total += self.pair_so[seg, obj, aff, sub[:, None]].sum()
        total += self.pair_oo[seg[:, :, None], obj[:, :, None], obj[:, None, :], aff[:, :, None], aff[:, None, :]].sum()
        total += self.temp_o[seg[:-1], obj, aff[:-1], aff[1:]].sum()
        total += self.temp_s[np.arange(s - 1), sub[:-1], sub[1:]].sum()
        return float(total)


def compute_potentials(graph: SegmentGraph, weights: Weights) -> Potentials:
    """The score tables of `graph` under `weights` (features times the matching weight block)."""
    if graph.sizes != weights.sizes:
        raise ValueError(
            f"compute_potentials: graph feature sizes {graph.sizes} do not match the weights' {weights.sizes}"
        )
    s, k = graph.n_segments, graph.n_objects
    f = _as_float
    node_o = f(graph.phi_o) @ weights.o.T
    node_s = f(graph.phi_s) @ weights.s.T
    pair_oo = (f(graph.phi_oo) @ weights.oo.reshape(K1 * K1, -1).T).reshape(s, k, k, K1, K1)
    pair_oo[:, np.arange(k), np.arange(k)] = 0.0
    pair_so = (f(graph.phi_so) @ weights.so.reshape(K1 * K2, -1).T).reshape(s, k, K1, K2)
    temp_o = (f(graph.phi_to) @ weights.to.reshape(K1 * K1, -1).T).reshape(s - 1, k, K1, K1)
    temp_s = (f(graph.phi_ts) @ weights.ts.reshape(K2 * K2, -1).T).reshape(s - 1, K2, K2)
    return Potentials(node_o, node_s, pair_oo, pair_so, temp_o, temp_s)


def energy(graph: SegmentGraph, weights: Weights, labels: Labels) -> float:
    """E(y) = w . Psi(x, y)."""
    return float(weights.flat() @ joint_feature(graph, labels))
