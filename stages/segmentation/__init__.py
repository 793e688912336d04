"""Temporal segmentation without ground truth (paper section 7.1). Segments are represented as in
stages.segments.

- dp: the dynamic program of Eq. 13 over an additive scorer, exact top-k.
- moves: random merge and split moves around a segmentation.
- heuristic: graph-based (Felzenszwalb-Huttenlocher) and uniform segmentations.
- vote: per-frame majority vote over candidate labelings.
- scorer: the DP's scorer from a fold's additive model, its length prior and start scores.
- boundary: boundary evidence (log-odds per position from the motion), learnt on training sessions.
- candidates: one session's DP, moves and heuristic candidates labelled by the full model, voted
  into Table 1's segmentations 'dp', 'dp_moves', 'heuristic', 'combined'.
- results: their prediction rows and frame-level / boundary metrics.
- training: what the segment step learns on a fold's training sessions before segmenting.
"""
