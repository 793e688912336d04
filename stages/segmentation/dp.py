"""The dynamic program of the paper's Eq. 13: the best labelled segmentations under an additive score.

    V(i, k) = max over previous label k' and length l <= L of
              V(i - l, k') + node(segment i-l+1 .. i, label k) + transition(k', k)

Positions are whatever the scorer is defined on (every frame, or every stride-th sampled frame);
segments come back 1-based and inclusive over those positions (segments.expand_sampled_segments
maps sampled positions back to frames).

Exact top-k: each (position, label) state keeps its k best partial paths, not just the best
(k-best Viterbi). The node score of a segment does not depend on the previous label, so the k
best ways into a state are found among "k best ways to end at position j and enter label k"
(computed once per j) plus the node score of each length, which keeps the work per position
vectorised over labels and lengths.

By default the k results are k *distinct segmentations* (each with its best labelling): a second
answer that only relabels a segment of the first adds no new candidate for the full model, which
relabels every candidate anyway. Partial paths in a state are then deduplicated by their boundary
set, which stays exact: of two partial paths with the same boundaries ending in the same state, any
completion of the lower one is beaten by the same completion of the higher one. `distinct=False`
gives the k best (segmentation, labelling) pairs instead.

Choice of the default maximum length L = 200 frames (at ~14 Hz; CAD120.md statistics of 1207
ground-truth segments): it covers the longest segment of every sub-activity except cleaning (max
271, 12 segments in all) and the long tail of null (max 510); the medians are 33-171 frames. A
segment longer than L is still representable as consecutive segments with the same label. The DP
cost grows linearly with L, and 200 keeps a 1300-frame video well under a second
(bench/segmentation.py). On positions that are blocks of `step` frames use
default_max_length(step). The scorer's cost grows with positions x L: a boundary every 5 frames
(the boundary metric's tolerance) rather than every frame scores 25 times fewer candidate
segments of a 1300-frame video, and its time falls about as much (bench/RESULTS.md,
"bench/segmentation.py").
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Protocol

import numpy as np

from stages.segments import Segment, validate_segmentation

DEFAULT_MAX_SEGMENT_FRAMES = 200
DEFAULT_TOP_K = 2


def default_max_length(stride: int = 1) -> int:
    """Default maximum segment length in positions when every `stride`-th frame is a position."""
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    return math.ceil(DEFAULT_MAX_SEGMENT_FRAMES / stride)


class SegmentScorer(Protocol):
    """The additive part of the energy, as the DP needs it. Higher scores are better."""

    @property
    def n_labels(self) -> int: ...

    def node_scores(self, end: int, max_length: int) -> np.ndarray:
        """(max_length, n_labels): row l - 1 scores the segment of length l ending at position
        `end` (0-based, inclusive) with each label; the DP asks only for max_length <= end + 1."""
        ...

    def transition_scores(self) -> np.ndarray:
        """(n_labels, n_labels): [k', k] scores label k following label k'."""
        ...

    def start_scores(self) -> np.ndarray:
        """(n_labels,): score of each label for the first segment (zeros when there is no prior)."""
        ...


@dataclass(frozen=True)
class FunctionScorer:
    """A SegmentScorer from a node-score function and fixed transition and start scores."""

    node_fn: Callable[[int, int], np.ndarray]
    transition: np.ndarray
    start: np.ndarray | None = None

    @property
    def n_labels(self) -> int:
        return int(self.transition.shape[0])

    def node_scores(self, end: int, max_length: int) -> np.ndarray:
        return self.node_fn(end, max_length)

    def transition_scores(self) -> np.ndarray:
        return self.transition

    def start_scores(self) -> np.ndarray:
        return np.zeros(self.n_labels) if self.start is None else self.start


def _table_rows(table: np.ndarray, end: int, max_length: int) -> np.ndarray:
    return table[end, :max_length]


def table_scorer(table: np.ndarray, transition: np.ndarray, start: np.ndarray | None = None) -> FunctionScorer:
    """A scorer over a precomputed table (n_positions, L, n_labels): table[e, l - 1, k] scores the
    segment of length l ending at position e with label k. (Picklable, for process executors.)"""
    return FunctionScorer(partial(_table_rows, table), transition, start)


@dataclass(frozen=True)
class ScoredSegmentation:
    segments: tuple[Segment, ...]  # 1-based inclusive positions, contiguous, covering 1..n
    labels: tuple[int, ...]  # one label index per segment
    score: float


def _checked_node_scores(scorer: SegmentScorer, end: int, length: int, n_labels: int) -> np.ndarray:
    node = np.asarray(scorer.node_scores(end, length), dtype=np.float64)
    if node.shape != (length, n_labels):
        raise ValueError(f"scorer.node_scores({end}, {length}) has shape {node.shape}, expected {(length, n_labels)}")
    if np.isnan(node).any():
        raise ValueError(f"scorer.node_scores({end}, {length}) contains NaN")
    return node


def fixed_scores(scorer: SegmentScorer) -> tuple[np.ndarray, np.ndarray]:
    """The scorer's transition (K, K) and start (K,) scores, checked."""
    n_labels = scorer.n_labels
    transition = np.asarray(scorer.transition_scores(), dtype=np.float64)
    start = np.asarray(scorer.start_scores(), dtype=np.float64)
    if transition.shape != (n_labels, n_labels) or start.shape != (n_labels,):
        raise ValueError(f"transition {transition.shape} / start {start.shape} do not match {n_labels} labels")
    if np.isnan(transition).any() or np.isnan(start).any():
        raise ValueError("transition or start scores contain NaN")
    return transition, start


def segmentation_score(segments: Sequence[Segment], labels: Sequence[int], scorer: SegmentScorer) -> float:
    """The additive score of one labelled segmentation (the quantity the DP maximises)."""
    transition, start = fixed_scores(scorer)
    labels = [int(k) for k in labels]
    score = start[labels[0]]
    for (first, last), label in zip(segments, labels):
        length = last - first + 1
        score += _checked_node_scores(scorer, last - 1, length, scorer.n_labels)[length - 1, label]
    score += transition[labels[:-1], labels[1:]].sum()
    return float(score)


def node_row(scorer: SegmentScorer, first: int, last: int) -> np.ndarray:
    """(n_labels,) node scores of the segment of positions first..last (1-based, inclusive)."""
    return _checked_node_scores(scorer, last - 1, last - first + 1, scorer.n_labels)[-1]


def segment_node_rows(starts: np.ndarray, n_positions: int, scorer: SegmentScorer) -> np.ndarray:
    """(S, n_labels) node scores of the segments that start at `starts` (1-based positions, the
    first 1) and cover 1..n_positions."""
    ends = np.append(starts[1:] - 1, n_positions)
    return np.stack([node_row(scorer, first, last) for first, last in zip(starts.tolist(), ends.tolist())])


def forward_messages(nodes: np.ndarray, transition: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(S, K): [i, k] the best score of segments 0..i labelled, segment i with label k."""
    forward = np.empty_like(nodes)
    forward[0] = start + nodes[0]
    for i in range(1, len(nodes)):
        forward[i] = (forward[i - 1][:, None] + transition).max(axis=0) + nodes[i]
    return forward


def backward_messages(nodes: np.ndarray, transition: np.ndarray) -> np.ndarray:
    """(S, K): [i, k] the best score of segments i+1.. labelled, given label k at segment i."""
    backward = np.zeros_like(nodes)
    for i in range(len(nodes) - 2, -1, -1):
        backward[i] = (transition + (nodes[i + 1] + backward[i + 1])[None, :]).max(axis=1)
    return backward


def _first_distinct(ids: np.ndarray) -> np.ndarray:
    """Per row of `ids` (already in preference order), True where the id appeared earlier in the row."""
    width = ids.shape[-1]
    earlier = np.tril(np.ones((width, width), dtype=bool), k=-1)
    return ((ids[..., :, None] == ids[..., None, :]) & earlier).any(axis=-1)


def _select_best(values: np.ndarray, ids: np.ndarray | None, top_k: int) -> tuple[np.ndarray, np.ndarray]:
    """Column indices and values of the top_k entries of each row of a 2-D array (ties: lower
    index first); with `ids`, only the first entry of each id counts. Missing entries get -inf."""
    rows = np.arange(values.shape[0])[:, None]
    order = np.argsort(-values, axis=1, kind="stable")
    if ids is None:
        chosen = order[:, :top_k]
        return chosen, values[rows, chosen]
    duplicate = _first_distinct(ids[rows, order]) | np.isneginf(values[rows, order])
    keep_first = np.argsort(duplicate, axis=1, kind="stable")[:, :top_k]
    chosen = order[rows, keep_first]
    return chosen, np.where(duplicate[rows, keep_first], -np.inf, values[rows, chosen])


def top_k_segmentations(
    n_positions: int,
    scorer: SegmentScorer,
    max_length: int = DEFAULT_MAX_SEGMENT_FRAMES,
    top_k: int = DEFAULT_TOP_K,
    distinct: bool = True,
) -> list[ScoredSegmentation]:
    """The top_k labelled segmentations of positions 1..n_positions into segments of length
    <= max_length, best first (fewer when fewer exist). Ties are broken deterministically
    (shorter last segment, then lower label, then lower rank)."""
    if n_positions < 1 or max_length < 1 or top_k < 1:
        raise ValueError(f"need n_positions, max_length, top_k >= 1, got {n_positions}, {max_length}, {top_k}")
    n_labels = scorer.n_labels
    transition, start = fixed_scores(scorer)
    shape = (n_positions + 1, n_labels, top_k)
    # value[i, k, r]: r-th best path over positions 0..i-1 whose last segment has label k;
    # enter[j, k, r]: r-th best path over 0..j-1 followed by a transition into label k.
    value = np.full(shape, -np.inf)
    length_of = np.zeros(shape, dtype=np.int64)
    enter_rank_of = np.zeros(shape, dtype=np.int64)
    enter = np.full(shape, -np.inf)
    prev_label_of = np.zeros(shape, dtype=np.int64)
    prev_rank_of = np.zeros(shape, dtype=np.int64)
    # Boundary-set ids (distinct mode): equal ids <=> equal boundaries; id 0 is the empty prefix.
    value_id = np.full(shape, -1, dtype=np.int64)
    enter_id = np.full(shape, -1, dtype=np.int64)
    enter[0, :, 0] = start
    enter_id[0, :, 0] = 0
    next_id = 1
    label_range = np.arange(n_labels)[:, None]

    for i in range(1, n_positions + 1):
        lmax = min(max_length, i)
        node = _checked_node_scores(scorer, i - 1, lmax, n_labels)
        # Row l - 1 <-> previous position j = i - l.
        candidates = enter[i - lmax : i][::-1] + node[:, :, None]  # (lmax, K, B)
        per_label = candidates.transpose(1, 0, 2).reshape(n_labels, lmax * top_k)
        chosen, best = _select_best(per_label, None, top_k)
        lengths = chosen // top_k + 1
        ranks = chosen % top_k
        value[i], length_of[i], enter_rank_of[i] = best, lengths, ranks
        if distinct:
            parents = enter_id[i - lengths, label_range, ranks]
            valid = np.isfinite(best)
            unique, inverse = np.unique(parents[valid], return_inverse=True)
            value_id[i][valid] = next_id + inverse
            next_id += len(unique)
        if i == n_positions:
            break
        # (K', B, K) -> per target label k, candidates over (k', r).
        into = (value[i][:, :, None] + transition[:, None, :]).reshape(n_labels * top_k, n_labels).T
        ids = np.broadcast_to(value_id[i].reshape(1, -1), into.shape) if distinct else None
        chosen, best = _select_best(into, ids, top_k)
        enter[i], prev_label_of[i], prev_rank_of[i] = best, chosen // top_k, chosen % top_k
        if distinct:
            enter_id[i] = np.where(np.isfinite(best), value_id[i].reshape(-1)[chosen], -1)

    final_ids = value_id[n_positions].reshape(1, -1) if distinct else None
    chosen, best = _select_best(value[n_positions].reshape(1, -1), final_ids, top_k)
    results = []
    for flat, score in zip(chosen[0], best[0]):
        if not np.isfinite(score):
            break
        results.append(
            _backtrack(
                int(flat) // top_k,
                int(flat) % top_k,
                n_positions,
                length_of,
                enter_rank_of,
                prev_label_of,
                prev_rank_of,
                float(score),
            )
        )
    return results


def _backtrack(
    label: int,
    rank: int,
    n_positions: int,
    length_of: np.ndarray,
    enter_rank_of: np.ndarray,
    prev_label_of: np.ndarray,
    prev_rank_of: np.ndarray,
    score: float,
) -> ScoredSegmentation:
    segments: list[Segment] = []
    labels: list[int] = []
    i = n_positions
    while i > 0:
        length = int(length_of[i, label, rank])
        enter_rank = int(enter_rank_of[i, label, rank])
        segments.append((i - length + 1, i))
        labels.append(label)
        i -= length
        if i > 0:
            label, rank = int(prev_label_of[i, label, enter_rank]), int(prev_rank_of[i, label, enter_rank])
    segments.reverse()
    labels.reverse()
    validate_segmentation(segments, n_positions)
    return ScoredSegmentation(tuple(segments), tuple(labels), score)


def best_with_segment_count(
    n_positions: int, scorer: SegmentScorer, n_segments: int, max_length: int = DEFAULT_MAX_SEGMENT_FRAMES
) -> ScoredSegmentation | None:
    """The best labelled segmentation of positions 1..n_positions into exactly `n_segments`
    segments of length <= max_length (None when there is none). Why: it separates how well the
    score places boundaries from how many it asks for (the diagnosis of bench/segmentation_diagnosis.py).

    The DP of Eq. 13 with the segment count as one more state: V_s(i, k) is the best path over
    positions 0..i-1 in s segments, the last with label k; vectorised over ends, lengths and labels
    for each s. Ties: the shorter last segment, then the lower label."""
    if n_positions < 1 or max_length < 1 or n_segments < 1:
        raise ValueError(
            f"need n_positions, max_length, n_segments >= 1, got {n_positions}, {max_length}, {n_segments}"
        )
    n_labels = scorer.n_labels
    transition, start = fixed_scores(scorer)
    length = min(max_length, n_positions)
    table = np.full((n_positions, length, n_labels), -np.inf)  # [end, l - 1, k]
    for end in range(n_positions):
        lmax = min(length, end + 1)
        table[end, :lmax] = _checked_node_scores(scorer, end, lmax, n_labels)
    ends = np.arange(n_positions)[:, None]
    previous = ends - np.arange(length)[None, :]  # (n, L): positions before the segment
    valid = previous >= 0
    enter = np.full((n_positions + 1, n_labels), -np.inf)  # [j, k]: paths over 0..j-1 entering k
    enter[0] = start
    lengths_of, labels_of = [], []
    value = np.full((n_positions + 1, n_labels), -np.inf)
    for s in range(n_segments):
        candidates = np.where(valid[:, :, None], enter[np.clip(previous, 0, None)], -np.inf) + table  # (n, L, K)
        best_length = candidates.argmax(axis=1)  # (n, K)
        value = np.full((n_positions + 1, n_labels), -np.inf)
        value[1:] = np.take_along_axis(candidates, best_length[:, None, :], axis=1)[:, 0]
        lengths_of.append(best_length + 1)
        if s + 1 < n_segments:
            into = value[:, :, None] + transition[None, :, :]  # (n + 1, K', K)
            labels_of.append(into.argmax(axis=1))
            enter = into.max(axis=1)
            enter[0] = -np.inf
    label = int(value[n_positions].argmax())
    score = float(value[n_positions, label])
    if not np.isfinite(score):
        return None
    segments: list[Segment] = []
    labels: list[int] = []
    i = n_positions
    for s in range(n_segments - 1, -1, -1):
        seg_length = int(lengths_of[s][i - 1, label])
        segments.append((i - seg_length + 1, i))
        labels.append(label)
        i -= seg_length
        if s > 0:
            label = int(labels_of[s - 1][i, label])
    segments.reverse()
    labels.reverse()
    validate_segmentation(segments, n_positions)
    return ScoredSegmentation(tuple(segments), tuple(labels), score)
