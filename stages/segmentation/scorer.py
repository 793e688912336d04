"""The DP's SegmentScorer from a fold's additive model (paper Eq. 13 over the additive part of Eq. 5).

Node score of a candidate segment with sub-activity k:

    w_s[k] . phi_s(segment)
    + sum over objects i of  max over affordances a allowed by i's type of
          ( w_o[a] . phi_o(i, segment) + w_so[a, k] . phi_so(i, segment) )

with every phi the binned additive-model features of the segment (stages.features.prefix, O(1)
per segment after prefix sums). The object-object edges (they couple the objects' affordances)
and the temporal object edges (they couple neighbouring segments' affordances) are left out: the
DP cannot carry them, and the full model relabels every candidate anyway. Transition score of
k' -> k: the temporal skeleton potential of the constant bias bit that
stages.detection.examples.with_transition_bias appends, plus the edge's binned features at their
training means. Those features (the joints' distances moved between the two segments' middle
frames) need the previous segment's length, which the DP's state does not hold; quantile binning
makes bit j of a column 1 on about j / 10 of the training edges (stages.features.binning), so
their expected potential is known without the data. Dropping them instead would drop most of the
transition prior: the top bit of every column (x <= the training maximum) is a second bias bit.

Boundary evidence (stages.segmentation.boundary): `with_start_scores` adds a score to every
segment by the position it starts at (the log-odds of a boundary there times a weight), which
the DP carries like the node score; the first segment of a session starts at no boundary.

Positions: a boundary may fall only on every `boundary_stride`-th frame (default 5, the boundary
metric's tolerance), which makes the table 25 times smaller than one position per frame; position
p covers frames p * stride .. (p + 1) * stride - 1 (0-based, the last one clipped), and
`sampled_frames` maps a position segmentation back to frames (segments.expand_sampled_segments).

Length prior: every segment adds a node term, so the additive score need not prefer the true
number of segments, and with trained weights it does not: on the simulated corpus the DP without
a prior cut the training sessions of a fold into many times the true number of segments, nearly
all of them the shortest allowed. A `LengthPrior` subtracts from each segment
cost + weight * z^2 / 2 with z = (log length - log_mean) / log_std, the log-normal fitted to the
training segment lengths; `fit_segment_cost` finds the constant cost at which the DP matches the
training segment count (the scale the prior's grid is built on, stages.segmentation.candidates).
With the prior chosen on the training fold (candidates.choose_scorer_terms) the DP's segment
counts came close to the truth's on held-out sessions; a constant cost alone did worse, because
the count-matching cost over- and under-segments different sessions (bench/RESULTS.md, "Length
prior").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from schemas.feature_tables import N_BINS
from schemas.vocab import AFFORDANCES, TYPE_AFFORDANCES
from stages.crf.energy import Weights
from stages.crf.graph import K_AFFORDANCES, K_SUB_ACTIVITIES
from stages.features.binning import BinThresholds
from stages.features.prefix import AdditiveFeatures
from stages.segmentation.dp import default_max_length, top_k_segmentations

DEFAULT_BOUNDARY_STRIDE = 5
ENDS_PER_CHUNK = 64  # end positions scored at once: bounds the memory of one batch of segments


def allowed_affordance_penalty(object_types: Sequence[str]) -> np.ndarray:
    """(K, K1): 0 where an object's type allows the affordance, -inf where it does not."""
    allowed = np.array([[a in TYPE_AFFORDANCES[t] for a in AFFORDANCES] for t in object_types], dtype=bool)
    return np.where(allowed, 0.0, -np.inf).reshape(len(object_types), K_AFFORDANCES)


@dataclass(frozen=True)
class LengthPrior:
    """Penalty of one DP segment by its length in frames (see module docstring)."""

    log_mean: float = 0.0
    log_std: float = 1.0
    weight: float = 0.0
    cost: float = 0.0

    def penalty(self, lengths: np.ndarray) -> np.ndarray:
        z = (np.log(np.asarray(lengths, dtype=np.float64)) - self.log_mean) / self.log_std
        return self.cost + self.weight * 0.5 * z**2


def log_normal_lengths(lengths: Sequence[int]) -> tuple[float, float]:
    """Mean and standard deviation of log segment lengths (the std at least 0.1)."""
    logs = np.log(np.asarray(lengths, dtype=np.float64))
    if logs.size == 0:
        raise ValueError("log_normal_lengths: no segment lengths")
    return float(logs.mean()), max(float(logs.std()), 0.1)


@dataclass(frozen=True)
class AdditiveScorer:
    """A SegmentScorer (stages.segmentation.dp) over a precomputed node table.

    table[e, l - 1, k]: node score of the segment of l positions ending at position e with label k
    (-inf where it would start before position 0), the length prior already subtracted."""

    table: np.ndarray  # (n_positions, max_length, K2)
    transition: np.ndarray  # (K2, K2)
    sampled_frames: np.ndarray  # (n_positions,) 1-based first frame of each position
    n_frames: int

    @property
    def n_labels(self) -> int:
        return K_SUB_ACTIVITIES

    @property
    def n_positions(self) -> int:
        return int(self.table.shape[0])

    @property
    def max_length(self) -> int:
        return int(self.table.shape[1])

    def node_scores(self, end: int, max_length: int) -> np.ndarray:
        return self.table[end, :max_length]

    def transition_scores(self) -> np.ndarray:
        return self.transition

    def start_scores(self) -> np.ndarray:
        return np.zeros(K_SUB_ACTIVITIES)

    @property
    def boundary_stride(self) -> int:
        return int(self.sampled_frames[1] - self.sampled_frames[0]) if self.n_positions > 1 else 1

    def with_segment_cost(self, cost: float) -> AdditiveScorer:
        """This scorer with `cost` more subtracted per segment."""
        return AdditiveScorer(self.table - cost, self.transition, self.sampled_frames, self.n_frames)

    def with_prior(self, prior: LengthPrior) -> AdditiveScorer:
        """This scorer with the prior's penalty subtracted per segment (lengths of l positions
        counted as l x the boundary stride frames)."""
        penalty = prior.penalty(np.arange(1, self.max_length + 1) * self.boundary_stride)
        return AdditiveScorer(self.table - penalty[None, :, None], self.transition, self.sampled_frames, self.n_frames)

    def with_start_scores(self, scores: np.ndarray) -> AdditiveScorer:
        """This scorer with scores[p] added to every segment that starts at position p > 0 (a
        boundary before position p; the session's first segment starts at no boundary)."""
        scores = np.asarray(scores, dtype=np.float64)
        if scores.shape != (self.n_positions,):
            raise ValueError(f"need one start score per position ({self.n_positions}), got shape {scores.shape}")
        starts = np.arange(self.n_positions)[:, None] - np.arange(self.max_length)[None, :]
        bonus = np.where(starts > 0, scores[np.clip(starts, 0, None)], 0.0)
        return AdditiveScorer(self.table + bonus[:, :, None], self.transition, self.sampled_frames, self.n_frames)


def segment_node_scores(
    features: AdditiveFeatures,
    thresholds: BinThresholds,
    weights: Weights,
    object_types: Sequence[str],
    starts: np.ndarray,
    ends: np.ndarray,
) -> np.ndarray:
    """(P, K2) additive node scores of the segments [starts[i], ends[i]] (0-based inclusive frames)."""
    seg = features.segment(starts, ends)
    cols = features.columns

    def bits(kind: str, values: np.ndarray) -> np.ndarray:
        return thresholds.binarize(kind, cols[kind], values).astype(np.float64)

    score = bits("skeleton", seg.skeleton) @ weights.s.T  # (P, K2)
    obj = bits("object", seg.object) @ weights.o.T + allowed_affordance_penalty(object_types)  # (P, K, K1)
    so = bits("skeleton_object", seg.skeleton_object) @ weights.so.reshape(K_AFFORDANCES * K_SUB_ACTIVITIES, -1).T
    so = so.reshape(obj.shape + (K_SUB_ACTIVITIES,))  # (P, K, K1, K2)
    return score + (obj[..., None] + so).max(axis=2).sum(axis=1)


def additive_scorer(
    features: AdditiveFeatures,
    thresholds: BinThresholds,
    weights: Weights,
    object_types: Sequence[str],
    boundary_stride: int = DEFAULT_BOUNDARY_STRIDE,
    max_length: int | None = None,
    prior: LengthPrior | None = None,
) -> AdditiveScorer:
    """The scorer of one session under the additive-model `weights` (whose temporal skeleton
    block ends with the transition-bias bit). `max_length` is in positions (default: the DP's
    default segment length in frames over the stride)."""
    if boundary_stride < 1:
        raise ValueError(f"boundary_stride must be >= 1, got {boundary_stride}")
    n_frames = features.n_frames
    n_positions = -(-n_frames // boundary_stride)
    length = default_max_length(boundary_stride) if max_length is None else max_length
    length = min(length, n_positions)
    table = np.full((n_positions, length, K_SUB_ACTIVITIES), -np.inf)
    offsets = np.arange(length)
    for first in range(0, n_positions, ENDS_PER_CHUNK):
        ends = np.arange(first, min(n_positions, first + ENDS_PER_CHUNK))
        starts = ends[:, None] - offsets[None, :]
        valid = starts >= 0
        frame_starts = starts[valid] * boundary_stride
        frame_ends = (
            np.minimum((np.broadcast_to(ends[:, None], starts.shape)[valid] + 1) * boundary_stride, n_frames) - 1
        )
        block = table[first : first + len(ends)]
        block[valid] = segment_node_scores(features, thresholds, weights, object_types, frame_starts, frame_ends)
    transition = expected_transition(weights, thresholds, features.columns["temporal_skeleton"])
    scorer = AdditiveScorer(table, transition, np.arange(n_positions) * boundary_stride + 1, n_frames)
    return scorer if prior is None else scorer.with_prior(prior)


def expected_transition(weights: Weights, thresholds: BinThresholds, columns: Sequence[str]) -> np.ndarray:
    """(K2, K2) temporal skeleton potential with the raw `columns`' bits at their training means
    (bit j of a column with fitted thresholds: j / N_BINS) and the bias bit, last, at 1."""
    fitted = thresholds.kinds["temporal_skeleton"]
    finite = np.isfinite(fitted.thresholds[[fitted.columns.index(c) for c in columns]]).all(axis=1)
    means = np.where(finite[:, None], np.arange(1, N_BINS + 1) / N_BINS, 0.0).reshape(-1)
    bits = np.append(means, 1.0)
    if bits.shape[0] != weights.ts.shape[-1]:
        raise ValueError(
            f"expected_transition: {len(columns)} temporal skeleton columns and the bias make {bits.shape[0]} "
            f"bits, the weights have {weights.ts.shape[-1]}"
        )
    return np.ascontiguousarray(weights.ts @ bits)


def best_segment_count(scorer: AdditiveScorer, cost: float) -> int:
    (best,) = top_k_segmentations(
        scorer.n_positions, scorer.with_segment_cost(cost), max_length=scorer.max_length, top_k=1
    )
    return len(best.segments)


def fit_segment_cost(scorers: Sequence[AdditiveScorer], true_counts: Sequence[int], iterations: int = 20) -> float:
    """The per-segment cost at which the DP's best segmentations of the (training) sessions have,
    summed over them, as many segments as their ground truth (bisection: the count falls as the
    cost grows). The cost may be negative (a model that prefers too few segments)."""
    if not scorers or len(scorers) != len(true_counts):
        raise ValueError("fit_segment_cost: need one true segment count per scorer")
    target = int(sum(true_counts))
    spread = max(float(np.abs(s.table[np.isfinite(s.table)]).max()) for s in scorers) * 2 + 1.0
    low, high = -spread, spread
    for _ in range(iterations):
        cost = (low + high) / 2
        found = sum(best_segment_count(s, cost) for s in scorers)
        low, high = (cost, high) if found > target else (low, cost)
    return float((low + high) / 2)
