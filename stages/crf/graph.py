"""The segment graph of one session as plain arrays, its labels, and which labels each node may take.

A `SegmentGraph` holds the binned (binary) feature vectors of every node and edge of the ATCRF graph
(paper Eq. 5, FEATURES_SPEC.md 5.2), independent of how the features were computed:

- per segment t: one sub-activity node (`phi_s[t]`) and one affordance node per object (`phi_o[t, i]`);
- within a segment: an object-object edge for every ordered pair i != j (`phi_oo[t, i, j]`; the
  diagonal is ignored) and a skeleton-object edge per object (`phi_so[t, i]`);
- between segments t and t + 1: a temporal edge per object (`phi_to[t, i]`) and one skeleton-skeleton
  temporal edge (`phi_ts[t]`).

The model has no bias term, so an all-zero feature vector contributes nothing: an edge the feature
builder drops (e.g. the temporal edge into the most recent segment, FEATURES_SPEC 5.2) is an all-zero row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.vocab import AFFORDANCE_INDEX, AFFORDANCES, SUB_ACTIVITIES, TYPE_AFFORDANCES

K_AFFORDANCES = len(AFFORDANCES)  # K1 = 12
K_SUB_ACTIVITIES = len(SUB_ACTIVITIES)  # K2 = 10


@dataclass(frozen=True)
class FeatureSizes:
    """Binned feature lengths of the six node/edge kinds (FEATURES_SPEC 5.3: 180/580/200/300/40/140)."""

    object: int
    skeleton: int
    object_object: int
    skeleton_object: int
    temporal_object: int
    temporal_skeleton: int


@dataclass(frozen=True)
class SegmentGraph:
    """Features of one session's segment graph; S = n_segments, K = n_objects (see module docstring)."""

    phi_o: np.ndarray  # (S, K, Fo)
    phi_s: np.ndarray  # (S, Fs)
    phi_oo: np.ndarray  # (S, K, K, Foo), [t, i, j] = edge from object i to object j
    phi_so: np.ndarray  # (S, K, Fso)
    phi_to: np.ndarray  # (S-1, K, Fot), [t, i] = object i from segment t to t+1
    phi_ts: np.ndarray  # (S-1, Fst)
    object_types: tuple[str, ...]

    def __post_init__(self) -> None:
        s, k = self.n_segments, self.n_objects
        expected = {
            "phi_o": (s, k),
            "phi_s": (s,),
            "phi_oo": (s, k, k),
            "phi_so": (s, k),
            "phi_to": (s - 1, k),
            "phi_ts": (s - 1,),
        }
        if s < 1:
            raise ValueError("SegmentGraph: need at least one segment")
        for name, lead in expected.items():
            array = getattr(self, name)
            if array.ndim != len(lead) + 1 or array.shape[:-1] != lead:
                raise ValueError(
                    f"SegmentGraph.{name}: shape {array.shape}, expected {lead + ('F',)} "
                    f"for {s} segments and {k} objects"
                )
        unknown = [t for t in self.object_types if t not in TYPE_AFFORDANCES]
        if unknown:
            raise ValueError(
                f"SegmentGraph.object_types: unknown types {unknown} (expected one of {sorted(TYPE_AFFORDANCES)})"
            )

    @property
    def n_segments(self) -> int:
        return int(self.phi_s.shape[0])

    @property
    def n_objects(self) -> int:
        return len(self.object_types)

    @property
    def sizes(self) -> FeatureSizes:
        return FeatureSizes(
            object=self.phi_o.shape[-1],
            skeleton=self.phi_s.shape[-1],
            object_object=self.phi_oo.shape[-1],
            skeleton_object=self.phi_so.shape[-1],
            temporal_object=self.phi_to.shape[-1],
            temporal_skeleton=self.phi_ts.shape[-1],
        )


@dataclass(frozen=True)
class Labels:
    """One label per node: class indices in schemas.vocab order; -1 marks an unlabelled (free) node."""

    sub_activity: np.ndarray  # (S,) int
    affordance: np.ndarray  # (S, K) int

    def __post_init__(self) -> None:
        if (
            self.sub_activity.ndim != 1
            or self.affordance.ndim != 2
            or self.affordance.shape[0] != self.sub_activity.shape[0]
        ):
            raise ValueError(
                f"Labels: shapes {self.sub_activity.shape} and {self.affordance.shape}, expected (S,) and (S, K)"
            )


@dataclass(frozen=True)
class AllowedLabels:
    """Which labels inference may give each node: boolean masks, True = allowed.

    Built from the object types (`allowed_from_types`), then optionally narrowed, e.g. to observed past
    labels (`fixed`). Inference ranges only over allowed labels, so narrowing also shrinks the chain
    backend's joint states.
    """

    sub_activity: np.ndarray  # (S, K2) bool
    affordance: np.ndarray  # (S, K, K1) bool

    def __post_init__(self) -> None:
        if (
            self.sub_activity.ndim != 2
            or self.affordance.ndim != 3
            or self.sub_activity.shape[0] != self.affordance.shape[0]
        ):
            raise ValueError(
                f"AllowedLabels: shapes {self.sub_activity.shape} and {self.affordance.shape}, "
                "expected (S, K2) and (S, K, K1)"
            )
        empty_sub = ~self.sub_activity.any(axis=1)
        empty_aff = ~self.affordance.any(axis=2)
        if empty_sub.any() or empty_aff.any():
            raise ValueError(
                f"AllowedLabels: a node allows no label (segments {np.flatnonzero(empty_sub).tolist()} for the "
                f"sub-activity, (segment, object) {np.argwhere(empty_aff).tolist()} for affordances)"
            )

    def allows(self, labels: Labels) -> bool:
        """True when every labelled node of `labels` carries an allowed label."""
        s_idx = np.arange(labels.sub_activity.shape[0])
        sub_ok = (labels.sub_activity < 0) | self.sub_activity[s_idx, np.maximum(labels.sub_activity, 0)]
        seg, obj = np.indices(labels.affordance.shape)
        aff_ok = (labels.affordance < 0) | self.affordance[seg, obj, np.maximum(labels.affordance, 0)]
        return bool(sub_ok.all() and aff_ok.all())

    def fixed(self, partial: Labels) -> AllowedLabels:
        """These masks with every labelled node of `partial` (>= 0) restricted to exactly its label.

        Used to condition on observed labels (anticipation fixes the past). A label the mask does not
        allow is a contradiction and raises ValueError.
        """
        if not self.allows(partial):
            raise ValueError("AllowedLabels.fixed: an observed label is not allowed for its node")
        sub = self.sub_activity.copy()
        labelled = partial.sub_activity >= 0
        sub[labelled] = np.eye(K_SUB_ACTIVITIES, dtype=bool)[partial.sub_activity[labelled]]
        aff = self.affordance.copy()
        labelled = partial.affordance >= 0
        aff[labelled] = np.eye(K_AFFORDANCES, dtype=bool)[partial.affordance[labelled]]
        return AllowedLabels(sub, aff)


def type_affordance_mask(object_types: tuple[str, ...]) -> np.ndarray:
    """(K, K1) bool: the affordances each object's type can take (CAD120.md)."""
    mask = np.zeros((len(object_types), K_AFFORDANCES), dtype=bool)
    for i, object_type in enumerate(object_types):
        mask[i, [AFFORDANCE_INDEX[a] for a in TYPE_AFFORDANCES[object_type]]] = True
    return mask


def allowed_from_types(graph: SegmentGraph, sub_activities: np.ndarray | None = None) -> AllowedLabels:
    """Per-type affordance restriction for every segment; `sub_activities` (K2,) or (S, K2) bool optionally
    restricts sub-activities (default: all allowed)."""
    s = graph.n_segments
    affordance = np.broadcast_to(type_affordance_mask(graph.object_types), (s, graph.n_objects, K_AFFORDANCES)).copy()
    if sub_activities is None:
        sub = np.ones((s, K_SUB_ACTIVITIES), dtype=bool)
    else:
        sub = np.broadcast_to(np.asarray(sub_activities, dtype=bool), (s, K_SUB_ACTIVITIES)).copy()
    return AllowedLabels(sub, affordance)


def unrestricted(graph: SegmentGraph) -> AllowedLabels:
    """Every label allowed for every node."""
    s, k = graph.n_segments, graph.n_objects
    return AllowedLabels(np.ones((s, K_SUB_ACTIVITIES), dtype=bool), np.ones((s, k, K_AFFORDANCES), dtype=bool))
