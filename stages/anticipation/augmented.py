"""The CRF energy of the past graph augmented with future segment nodes (ATCRF-discrete).

Future frames repeat the last observed frame (`repeat_last_frame`), so every future segment has
the same node and within-segment edge features (those of a one-frame segment at t + 1), two
consecutive future segments the same temporal edge, and only the temporal edge from the current
segment into the first future one depends on the future (through the frames elapsed between
their middle frames). Features come from the same code as observed ones (stages.features.segment)
and are binned with the fold's thresholds (stages.detection.examples.session_graph); potentials
come from stages.crf.energy. The past's labels are fixed, so the past's own terms are the same
for every hypothesis: the energy of a future is that of the chain current segment -> future
segments, which differs from the whole augmented graph's by a constant.
"""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np

from stages.anticipation.observe import ObservedPast
from stages.crf.energy import Potentials, Weights, compute_potentials
from stages.crf.graph import Labels
from stages.detection.examples import session_graph
from stages.features.binning import BinThresholds
from stages.features.frame import FrameQuantities
from stages.features.segment import RawBlocks, SegmentFeatureBuilder, features_for_segments
from stages.features.stride import SampledSegments


def repeat_last_frame(frames: FrameQuantities, n: int, start: int = 0) -> FrameQuantities:
    """`frames` from position `start` on, followed by `n` copies of the last frame (numbered on
    after it)."""
    out = {}
    for f in fields(frames):
        value = getattr(frames, f.name)
        if isinstance(value, np.ndarray):
            value = np.concatenate([value[start:], np.repeat(value[-1:], n, axis=0)])
        out[f.name] = value
    numbers = frames.frame_numbers
    out["frame_numbers"] = np.concatenate([numbers[start:], numbers[-1] + 1 + np.arange(n)])
    return FrameQuantities(**out)


class FutureEnergy:
    """Energies of futures after one observed past: per future, the first future segment's start
    and length fix its middle frame, hence the temporal edge into it. Only the frames from the
    current segment's start on are needed (positions here are relative to it)."""

    def __init__(self, past: ObservedPast, thresholds: BinThresholds, weights: Weights, extent: int):
        self.origin = int(past.starts[-1])
        self.now = past.observed_until - self.origin  # the last observed frame, relative
        self.frames = repeat_last_frame(past.frames, max(extent, 2), self.origin)
        self.stride = past.features.stride
        numbers = self.frames.frame_numbers
        segments = [(int(numbers[0]), int(numbers[self.now]))]
        segments += [(int(numbers[self.now + 1]),) * 2, (int(numbers[self.now + 2]),) * 2]
        self.base = features_for_segments(self.frames, segments, self.stride)
        self.builder = SegmentFeatureBuilder(self.frames, self.stride)
        self.current_middle = int(SampledSegments.of(np.array([0]), np.array([self.now]), self.stride).middles[0])
        self.thresholds = thresholds
        self.weights = weights
        self.current = (int(past.labels.sub_activity[-1]), past.labels.affordance[-1])

    def first_middles(self, first_starts: np.ndarray, first_lengths: np.ndarray) -> np.ndarray:
        """Positions of the middle frames of first future segments (0-based over the session)."""
        return SampledSegments.of(first_starts, first_starts + first_lengths - 1, self.stride).middles

    def potentials(self, middles: np.ndarray) -> Potentials:
        """Potentials of a synthetic chain: node rows 0 = current segment, 1.. = future template;
        temporal rows 0..P-1 = current -> a first future segment with these middles, row P =
        future -> future."""
        p = len(middles)
        b = self.base.arrays
        rows = np.r_[0, np.ones(p + 1, dtype=np.int64)]
        earlier = np.r_[np.full(p, self.current_middle), self.now + 1]
        later = np.r_[np.asarray(middles) - self.origin, self.now + 2]
        arrays = RawBlocks(
            object=b.object[rows],
            skeleton=b.skeleton[rows],
            object_object=b.object_object[rows],
            skeleton_object=b.skeleton_object[rows],
            temporal_object=self.builder.temporal_object_edges(earlier, later),
            temporal_skeleton=self.builder.temporal_skeleton_edges(earlier, later),
        )
        keys = {
            name: getattr(self.base, name)[rows]
            for name in ("start_frames", "end_frames", "middle_frames", "n_sampled", "centroid_imputed_fraction")
        }
        synthetic = replace(self.base, arrays=arrays, **keys)
        return compute_potentials(session_graph(synthetic, self.thresholds, additive=False), self.weights)

    def energies(
        self,
        first_index: np.ndarray,
        subs: list[tuple[int, ...]],
        affs: list[tuple[tuple[int, ...], ...]],
        pot: Potentials,
    ) -> np.ndarray:
        """Energy of each future (its segments' sub-activities and affordances; `first_index` its
        row among the potentials' first temporal edges) over the chain current -> future segments."""
        p = pot.temp_s.shape[0] - 1
        out = np.zeros(len(subs))
        for n, (row, sub, aff) in enumerate(zip(first_index, subs, affs)):
            m = len(sub)
            nodes = np.r_[0, np.ones(m, dtype=np.int64)]
            temporal = np.r_[row, np.full(max(m - 1, 0), p)].astype(np.int64)[:m]
            chain = Potentials(
                pot.node_o[nodes],
                pot.node_s[nodes],
                pot.pair_oo[nodes],
                pot.pair_so[nodes],
                pot.temp_o[temporal],
                pot.temp_s[temporal],
            )
            labels = Labels(
                np.array([self.current[0], *sub], dtype=np.int64),
                np.vstack([self.current[1], np.asarray(aff, dtype=np.int64).reshape(m, len(self.current[1]))]),
            )
            out[n] = chain.score(labels)
        return out
