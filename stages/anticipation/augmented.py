"""The CRF energy of the past graph augmented with future segment nodes (ATCRF-discrete).

Future frames repeat the last observed frame (`repeat_last_frame`), so every future segment has
the same node and within-segment edge features (those of a one-frame segment at t + 1), two
consecutive future segments the same temporal edge, and only the temporal edge from the current
segment into the first future one depends on the future (through the frames elapsed between
their middle frames). So only the frames the features read are built (`frames_at`): the current
segment, two future frames for the node templates, and the two ends of each temporal edge.
Features come from the same code as observed ones (stages.features.segment) and are binned with
the fold's thresholds (stages.detection.examples.session_graph); potentials come from
stages.crf.energy. The past's labels are fixed but the current segment's sub-activity, so the
past's own terms are the same for every hypothesis, and those of the current segment's label are
in the proposal (stages.anticipation.methods.current_labels): the energy of a future is that of
its future segment nodes and of the temporal edges current segment -> future segments, which
differs from the whole augmented graph's, less the current segment's terms, by a constant.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from stages.anticipation.observe import ObservedPast
from stages.crf.energy import Potentials, Weights, compute_potentials
from stages.detection.examples import session_graph
from stages.features.binning import BinThresholds
from stages.features.frame import FrameQuantities
from stages.features.segment import FeatureSet, RawBlocks, SegmentFeatureBuilder, features_for_segments
from stages.features.stride import SampledSegments


def frames_at(frames: FrameQuantities, positions: np.ndarray) -> FrameQuantities:
    """The quantities of `frames` at `positions`, a position past the last frame being a copy of
    the last frame numbered on after it (the future of `repeat_last_frame`)."""
    positions = np.asarray(positions, dtype=np.int64)
    index = np.minimum(positions, frames.n_frames - 1)
    out = {}
    for f in fields(frames):
        value = getattr(frames, f.name)
        out[f.name] = value[index] if isinstance(value, np.ndarray) else value
    out["frame_numbers"] = frames.frame_numbers[index] + (positions - index)
    return FrameQuantities(**out)


def repeat_last_frame(frames: FrameQuantities, n: int, start: int = 0) -> FrameQuantities:
    """`frames` from position `start` on, followed by `n` copies of the last frame (numbered on
    after it)."""
    return frames_at(frames, np.arange(start, frames.n_frames + n))


class FutureEnergy:
    """Energies of futures after one observed past: per future, the first future segment's start
    and length fix its middle frame, hence the temporal edge into it. Only the frames from the
    current segment's start on are needed (positions here are relative to it), and of the future
    only two frames (the node templates) and the frame numbers of the first segments' middles."""

    def __init__(self, past: ObservedPast, thresholds: BinThresholds, weights: Weights):
        self.origin = int(past.starts[-1])
        self.now = past.observed_until - self.origin  # the last observed frame, relative
        self.frames = repeat_last_frame(past.frames, 2, self.origin)
        self.stride = past.features.stride
        numbers = self.frames.frame_numbers
        segments = [(int(numbers[0]), int(numbers[self.now]))]
        segments += [(int(numbers[self.now + 1]),) * 2, (int(numbers[self.now + 2]),) * 2]
        self.base = features_for_segments(self.frames, segments, self.stride)
        self.current_middle = int(SampledSegments.of(np.array([0]), np.array([self.now]), self.stride).middles[0])
        self.thresholds = thresholds
        self.weights = weights
        self.current_affordances = past.labels.affordance[-1]

    def first_middles(self, first_starts: np.ndarray, first_lengths: np.ndarray) -> np.ndarray:
        """Positions of the middle frames of first future segments (0-based over the session)."""
        return SampledSegments.of(first_starts, first_starts + first_lengths - 1, self.stride).middles

    def potentials(self, middles: np.ndarray) -> Potentials:
        """Potentials of the synthetic chain of `synthetic_features`."""
        return compute_potentials(session_graph(self.synthetic_features(middles), self.thresholds, False), self.weights)

    def synthetic_features(self, middles: np.ndarray) -> FeatureSet:
        """Raw features of a synthetic chain: node rows 0 = current segment, 1.. = future template;
        temporal rows 0..P-1 = current -> a first future segment with these middles, row P =
        future -> future."""
        p = len(middles)
        b = self.base.arrays
        rows = np.r_[0, np.ones(p + 1, dtype=np.int64)]
        earlier = np.r_[np.full(p, self.current_middle), self.now + 1]
        later = np.r_[np.asarray(middles) - self.origin, self.now + 2]
        # A temporal edge sums the steps between its two middle frames: a builder over the frames
        # from the current segment's start to the farthest middle (the future repeating the last one).
        span = SegmentFeatureBuilder(frames_at(self.frames, np.arange(int(later.max()) + 1)), self.stride)
        arrays = RawBlocks(
            object=b.object[rows],
            skeleton=b.skeleton[rows],
            object_object=b.object_object[rows],
            skeleton_object=b.skeleton_object[rows],
            temporal_object=span.temporal_object_edges(earlier, later),
            temporal_skeleton=span.temporal_skeleton_edges(earlier, later),
        )
        keys = {
            name: getattr(self.base, name)[rows]
            for name in ("start_frames", "end_frames", "middle_frames", "n_sampled", "centroid_imputed_fraction")
        }
        return replace(self.base, arrays=arrays, **keys)

    def energies(
        self,
        first_index: np.ndarray,
        currents: list[int],
        subs: list[tuple[int, ...]],
        affs: list[tuple[tuple[int, ...], ...]],
        pot: Potentials,
    ) -> np.ndarray:
        """Energy of each future (the current segment's sub-activity, its future segments'
        sub-activities and affordances; `first_index` its row among the potentials' first temporal
        edges): the future nodes' terms (node template row 1) and the temporal edges from the
        current segment on (`chain_energies`)."""
        p = pot.temp_s.shape[0] - 1
        first_index = np.asarray(first_index, dtype=np.int64).reshape(-1)
        ones = np.ones(len(subs), dtype=np.int64)
        rows = ChainRows(ones, ones, first_index, p * ones, p * ones)
        return chain_energies(pot, currents, self.current_affordances, subs, affs, rows)


@dataclass(frozen=True)
class ChainRows:
    """Per future, the rows of a synthetic chain's potentials its future segments read: the node
    row of its first future segment and of every later one, the temporal row current -> first,
    first -> second, and between any two later segments."""

    first_node: np.ndarray  # (F,) int64
    later_node: np.ndarray  # (F,)
    first_edge: np.ndarray  # (F,)
    second_edge: np.ndarray  # (F,)
    later_edge: np.ndarray  # (F,)


def chain_energies(
    pot: Potentials,
    currents: list[int],
    current_affordances: np.ndarray,
    subs: list[tuple[int, ...]],
    affs: list[tuple[tuple[int, ...], ...]],
    rows: ChainRows,
) -> np.ndarray:
    """Energy of each future: its future nodes' terms and the temporal edges from the current
    segment on, as `Potentials.score` sums them, computed for all futures of the same number of
    segments at once (the same terms, summed over the same trailing axes, so the same floats); 0
    for a future without future segments."""
    k = len(current_affordances)
    counts = np.array([len(s) for s in subs], dtype=np.int64)
    out = np.zeros(len(subs))
    for m in np.unique(counts[counts > 0]):
        chosen = np.flatnonzero(counts == m)
        g, s = len(chosen), int(m) + 1
        sub = np.empty((g, s), dtype=np.int64)
        sub[:, 0] = np.asarray(currents, dtype=np.int64)[chosen]
        sub[:, 1:] = np.array([subs[i] for i in chosen], dtype=np.int64).reshape(g, s - 1)
        aff = np.empty((g, s, k), dtype=np.int64)
        aff[:, 0] = current_affordances
        aff[:, 1:] = np.array([affs[i] for i in chosen], dtype=np.int64).reshape(g, s - 1, k)
        fs, fa = sub[:, 1:], aff[:, 1:]
        node = np.repeat(rows.later_node[chosen, None], s - 1, axis=1)
        node[:, 0] = rows.first_node[chosen]
        obj = np.arange(k)
        n3 = node[..., None]
        total = pot.node_s[node, fs].sum(axis=1) + pot.node_o[n3, obj, fa].sum(axis=(1, 2))
        total += pot.pair_so[n3, obj, fa, fs[..., None]].sum(axis=(1, 2))
        total += pot.pair_oo[n3[..., None], obj[:, None], obj[None, :], fa[..., :, None], fa[..., None, :]].sum(
            axis=(1, 2, 3)
        )
        temporal = np.repeat(rows.later_edge[chosen, None], s - 1, axis=1)
        temporal[:, 0] = rows.first_edge[chosen]
        if s > 2:
            temporal[:, 1] = rows.second_edge[chosen]
        total += pot.temp_o[temporal[..., None], obj, aff[:, :-1], aff[:, 1:]].sum(axis=(1, 2))
        total += pot.temp_s[temporal, sub[:, :-1], sub[:, 1:]].sum(axis=1)
        out[chosen] = total
    return out
