"""Merge and split moves around the DP's answers, sampled by their DP score (paper section 7.1).

The DP's top answers use only the additive part of the energy; sampling nearby segmentations
and labelling each with the full model lets the non-additive terms and the vote correct them.
A move toggles one boundary slot chosen uniformly among the positions 2..n: where a boundary
is, it is removed (a merge of the two segments around it); where none is, one is added (a split
of the segment around it). The proposal is symmetric, so a Metropolis chain that accepts a move
with probability min(1, exp((score_new - score_old) / temperature)), the score being the
segmentation's DP score with its best labelling (dp.best_labelling_score), visits segmentations
in proportion to exp(score / temperature). Every `proposals_per_candidate` proposals the chain's
state is one candidate, repeats included: the per-frame vote over the candidates then estimates
the labels' marginal under that distribution rather than counting every random neighbour alike.
Why not uniform random moves: a random merge or split of the DP's best is, on average, worse
than it and strongly correlated with it, so a vote over such moves could not beat the DP's best
(measured on the simulated benchmark: the ordering dp_moves >= dp held at one seed and failed at
another, and more moves made it worse). At temperature infinity every move is accepted: a random
walk of merges and splits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from stages.segmentation.dp import SegmentScorer, best_labelling_score
from stages.segmentation.segments import Segment, segments_from_starts, starts_of, validate_segmentation

DEFAULT_N_CANDIDATES = 10
DEFAULT_TEMPERATURE = 1.0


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
    starts = starts_of(segments)
    score = best_labelling_score(starts, n_positions, scorer, max_length)
    candidates: list[list[Segment]] = []
    for _ in range(n_candidates):
        toggles = rng.integers(2, n_positions + 1, size=every)
        accepts = rng.random(every)
        for slot, accept in zip(toggles.tolist(), accepts.tolist()):
            where = int(np.searchsorted(starts, slot))
            present = where < len(starts) and starts[where] == slot
            proposal = np.delete(starts, where) if present else np.insert(starts, where, slot)
            new_score = best_labelling_score(proposal, n_positions, scorer, max_length)
            if new_score == -math.inf:
                continue
            if new_score >= score or accept < math.exp((new_score - score) / temperature):
                starts, score = proposal, new_score
        candidates.append(segments_from_starts(starts, n_positions))
    return candidates
