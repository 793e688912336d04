"""From a session's feature tables and segment labels to what the CRF consumes.

The temporal skeleton edge gets one constant bias bit, in both models: it gives the CRF a
learned sub-activity transition prior (the paper's Eq. 13 has a transition term), the only
transition term the segmentation DP can carry (the edge's features, the joints' distances moved
between two segments' middle frames, depend on the previous segment's length, which the DP's
state does not hold).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from schemas.vocab import AFFORDANCE_INDEX, AFFORDANCES, SUB_ACTIVITIES, SUB_ACTIVITY_INDEX
from stages.crf.graph import Labels, SegmentGraph
from stages.features.binning import BinThresholds, apply_bins, to_graph_arrays
from stages.features.segment import FeatureSet, additive_only
from stages.session import Labeling, SegmentLabel


@dataclass(frozen=True)
class SessionFeatures:
    """One session's raw features under one segmentation, with its labels when known."""

    features: FeatureSet
    activity: str
    truth: Labels | None  # ground-truth labels of the segments, None when unlabelled

    @property
    def known_truth(self) -> Labels:
        """`truth`, where the session must be labelled (training)."""
        if self.truth is None:
            raise ValueError(f"session {self.features.session_id} has no ground-truth labels")
        return self.truth


def labels_of(labeling: Labeling, n_objects: int) -> Labels:
    """Vocabulary indices of a labeling's segments."""
    sub = np.array([SUB_ACTIVITY_INDEX[s.sub_activity] for s in labeling.segments], dtype=np.int64)
    aff = np.array([[AFFORDANCE_INDEX[a] for a in s.affordances] for s in labeling.segments], dtype=np.int64)
    return Labels(sub, aff.reshape(len(labeling.segments), n_objects))


def labeling_of(
    labels: Labels,
    features: FeatureSet,
    method: str,
    segmentation: str,
    activity: str = "",
    scores: np.ndarray | None = None,
) -> Labeling:
    """The inverse of labels_of over the segments of `features`."""
    segments = tuple(
        SegmentLabel(
            start_frame=int(features.start_frames[t]),
            end_frame=int(features.end_frames[t]),
            sub_activity=SUB_ACTIVITIES[int(labels.sub_activity[t])],
            affordances=tuple(AFFORDANCES[int(a)] for a in labels.affordance[t]),
            score=float(scores[t]) if scores is not None else float("nan"),
        )
        for t in range(features.n_segments)
    )
    return Labeling(method, segmentation, activity, features.object_ids, segments)


def with_transition_bias(graph: SegmentGraph) -> SegmentGraph:
    bias = np.ones((graph.phi_ts.shape[0], 1))
    return replace(graph, phi_ts=np.concatenate([graph.phi_ts, bias], axis=1))


def session_graph(features: FeatureSet, thresholds: BinThresholds, additive: bool) -> SegmentGraph:
    """The binned segment graph of one session for the full or the additive-only model."""
    chosen = additive_only(features) if additive else features
    return with_transition_bias(to_graph_arrays(apply_bins(chosen, thresholds)))
