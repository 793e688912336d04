"""Features of the additive model for any candidate segment in O(features) (paper section 7.1:
"integral images"; issue 5 item 1), for the segmentation DP.

After O(frames x features) precomputation (prefix sums of step lengths per stride residue,
stages.features.stride), a candidate segment's additive columns are differences of prefix sums
(distance moved) or of two frame values (displacement), and its single-frame columns are lookups;
no pass over the segment's frames is made. The temporal edges' additive columns (vertical
displacement and distances moved between two middle frames) come from the same prefix sums. The columns are those of
`schemas.feature_tables.column_names(kind, additive_only=True)`, equal to what
`stages.features.segment.additive_only(raw_features(...))` gives for the same segments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.feature_tables import KINDS, column_names
from stages.features.frame import FrameQuantities
from stages.features.segment import SegmentFeatureBuilder, shared_builder
from stages.features.stride import DEFAULT_STRIDE


@dataclass(frozen=True)
class CandidateSegmentFeatures:
    """Additive-model raw features of P candidate segments (columns: `column_names(kind, True)`)."""

    object: np.ndarray  # (P, K, Fo_add)
    skeleton: np.ndarray  # (P, Fs_add)
    object_object: np.ndarray  # (P, K, K, Foo_add), diagonal NaN
    skeleton_object: np.ndarray  # (P, K, Fso_add)
    middles: np.ndarray  # (P,) 0-based frame position of each segment's middle sampled frame


class AdditiveFeatures:
    """Additive-model features of arbitrary segments of one session (0-based inclusive frame
    positions), vectorised over many (start, end) pairs."""

    def __init__(
        self, frames: FrameQuantities, stride: int = DEFAULT_STRIDE, builder: SegmentFeatureBuilder | None = None
    ):
        """`builder`: a SegmentFeatureBuilder of these `frames` and `stride` to share (else one is made)."""
        self._builder = shared_builder(frames, stride, builder)
        self.columns = {kind: column_names(kind, additive_only=True) for kind in KINDS}

    @property
    def n_frames(self) -> int:
        return self._builder.frames.n_frames

    def segment(self, starts: np.ndarray | int, ends: np.ndarray | int) -> CandidateSegmentFeatures:
        """Node and intra-segment edge features of the segments [starts[i], ends[i]]."""
        b = self._builder
        seg = b.sample(np.atleast_1d(starts), np.atleast_1d(ends))
        return CandidateSegmentFeatures(
            object=b.object_nodes(seg, additive_only=True),
            skeleton=b.skeleton_nodes(seg, additive_only=True),
            object_object=b.object_object_edges(seg, additive_only=True),
            skeleton_object=b.skeleton_object_edges(seg, additive_only=True),
            middles=seg.middles,
        )

    def temporal(self, earlier_middles: np.ndarray, later_middles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Temporal object (P2, K, Fot_add) and skeleton (P2, Fst_add) features between segments
        with the given middle frames (`CandidateSegmentFeatures.middles`)."""
        earlier = np.atleast_1d(earlier_middles)
        later = np.atleast_1d(later_middles)
        b = self._builder
        return b.temporal_object_edges(earlier, later, additive_only=True), b.temporal_skeleton_edges(
            earlier, later, additive_only=True
        )
