"""Merge and split moves around the DP's answers, sampled by their DP score (paper section 7.1).

The DP's top answers use only the additive part of the energy; sampling nearby segmentations
and labelling each with the full model lets the non-additive terms and the vote correct them.
A move toggles one boundary slot chosen uniformly among the positions 2..n: where a boundary
is, it is removed (a merge of the two segments around it); where none is, one is added (a split
of the segment around it). The proposal is symmetric, so a Metropolis chain that accepts a move
with probability min(1, exp((score_new - score_old) / temperature)), the score being the
segmentation's DP score with its best labelling (a Viterbi pass over its segments), visits segmentations
in proportion to exp(score / temperature). Every `proposals_per_candidate` proposals the chain's
state is one candidate, repeats included: the per-frame vote over the candidates then estimates
the labels' marginal under that distribution rather than counting every random neighbour alike.
Why not uniform random moves: a random merge or split of the DP's best is, on average, worse
than it and strongly correlated with it, so a vote over such moves could not beat the DP's best
(measured on the simulated benchmark: the ordering dp_moves >= dp held at one seed and failed at
another, and more moves made it worse; bench/RESULTS.md, "Segmentation without ground truth").
At temperature infinity every move is accepted: a random walk of merges and splits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from stages.segmentation.dp import (
    SegmentScorer,
    backward_messages,
    fixed_scores,
    forward_messages,
    node_row,
    segment_node_rows,
)
from stages.segments import Segment, segments_from_starts, starts_of, validate_segmentation

DEFAULT_N_CANDIDATES = 10
DEFAULT_TEMPERATURE = 1.0


class ChainState:
    """A segmentation of positions 1..n with its DP score under its best labelling, kept as the
    node scores and the forward and backward Viterbi messages of its segments: a move changes one
    or two segments, so its score is the old messages on either side joined through the new
    segments' node scores, O(labels^2) instead of a pass over every segment (timed by
    bench/segmentation.py: bench/RESULTS.md, "bench/segmentation.py")."""

    def __init__(self, starts: np.ndarray, n_positions: int, scorer: SegmentScorer, max_length: int):
        self.n_positions, self.scorer, self.max_length = n_positions, scorer, max_length
        self.transition, self.start = fixed_scores(scorer)
        starts = np.asarray(starts, dtype=np.int64)
        self._set(starts, segment_node_rows(starts, n_positions, scorer))

    def _set(self, starts: np.ndarray, nodes: np.ndarray) -> None:
        self.starts, self.nodes = starts, nodes
        self.forward = forward_messages(nodes, self.transition, self.start)
        self.backward = backward_messages(nodes, self.transition)
        self.score = float(self.forward[-1].max())

    def toggle(self, slot: int) -> tuple[np.ndarray, int, int, np.ndarray, float]:
        """The move that toggles the boundary before position `slot` (2..n): the new starts, the
        old segments first..last it replaces, the new segments' node scores and the new score
        (-inf when a merged segment would be longer than max_length)."""
        starts, n = self.starts, self.n_positions
        where = int(np.searchsorted(starts, slot))
        if where < len(starts) and starts[where] == slot:  # merge segments where - 1 and where
            first, last = where - 1, where
            end = int(starts[where + 1]) - 1 if where + 1 < len(starts) else n
            new_starts = np.delete(starts, where)
            if end - int(starts[first]) + 1 > self.max_length:
                return new_starts, first, last, self.nodes[:0], -math.inf
            rows = node_row(self.scorer, int(starts[first]), end)[None, :]
        else:  # split segment where - 1 before slot
            first = last = where - 1
            end = int(starts[where]) - 1 if where < len(starts) else n
            new_starts = np.insert(starts, where, slot)
            rows = np.stack([node_row(self.scorer, int(starts[first]), slot - 1), node_row(self.scorer, slot, end)])
        best = (
            self.start + rows[0]
            if first == 0
            else (self.forward[first - 1][:, None] + self.transition).max(axis=0) + rows[0]
        )
        for row in rows[1:]:
            best = (best[:, None] + self.transition).max(axis=0) + row
        return new_starts, first, last, rows, float((best + self.backward[last]).max())

    def accept(self, new_starts: np.ndarray, first: int, last: int, rows: np.ndarray) -> None:
        self._set(new_starts, np.concatenate([self.nodes[:first], rows, self.nodes[last + 1 :]]))


def sampled_moves(
    segments: Sequence[Segment],
    scorer: SegmentScorer,
    n_positions: int,
    max_length: int,
    n_candidates: int = DEFAULT_N_CANDIDATES,
    temperature: float = DEFAULT_TEMPERATURE,
    proposals_per_candidate: int | None = None,
    seed: int = 0,
) -> list[list[Segment]]:
    """n_candidates states of a Metropolis chain of merge/split moves that starts at `segments`
    (positions 1..n_positions), one every `proposals_per_candidate` proposals (default: as many
    as there are boundary slots, n_positions - 1), repeats and `segments` itself included.
    Deterministic for a seed. No candidates when there is no slot to toggle (one position)."""
    validate_segmentation(segments, n_positions)
    if n_candidates < 0 or not temperature > 0:
        raise ValueError(f"need n_candidates >= 0 and temperature > 0; got {n_candidates}, {temperature}")
    slots = n_positions - 1
    if slots == 0 or n_candidates == 0:
        return []
    every = slots if proposals_per_candidate is None else proposals_per_candidate
    if every < 1:
        raise ValueError(f"need proposals_per_candidate >= 1, got {every}")
    rng = np.random.default_rng(seed)
    chain = ChainState(starts_of(segments), n_positions, scorer, max_length)
    candidates: list[list[Segment]] = []
    for _ in range(n_candidates):
        toggles = rng.integers(2, n_positions + 1, size=every)
        accepts = rng.random(every)
        for slot, accept in zip(toggles.tolist(), accepts.tolist()):
            new_starts, first, last, rows, new_score = chain.toggle(slot)
            if new_score == -math.inf:
                continue
            if new_score >= chain.score or accept < math.exp((new_score - chain.score) / temperature):
                chain.accept(new_starts, first, last, rows)
        candidates.append(segments_from_starts(chain.starts, n_positions))
    return candidates
