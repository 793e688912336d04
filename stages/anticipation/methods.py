"""The anticipation methods that need no trajectories (Table 2's first rows; ANTICIPATION.md).

Each turns an observed past into weighted futures of `max(horizons)` frames: the current
segment's labels until it ends, then future segments, chained until the horizon is covered. The
futures of a shorter horizon are their first frames (identical ones merged: the marginal).
- chance: uniform labels (sub-activity never null, affordances among those the object's type
  allows); `n_hypotheses` distinct constant futures of equal weight, so the top 3 are three
  distinct uniform draws.
- nn_exemplar: the training segments nearest the current one (L1 distance of the binned
  sub-activity node features), aligned at the time spent in the segment; a future is the labels
  of the frames that followed in the exemplar's video (an object takes the affordance of the
  exemplar session's first object of its type, its current one where there is none); weight
  1 / (1 + distance).
- co_occurrence (KGS + transitions): the CRF's past labels; the next segments' labels from the
  first-order table given the last labels (a beam over the table's most likely chains), each
  segment lasting the median of the duration model (the current one the median remaining time
  given the time spent).
- markov: the same with the second-order table: the semi-Markov floor the full model must beat.
  (Three equally likely lengths per segment, the duration model's tertile medians, were tried:
  the top 3 then differ in timing more than in labels, and top-3 fell at every horizon.)
- atcrf_discrete: the markov futures re-weighted by the CRF: weight proportional to
  q(future) exp(E / temperature), E the fold's full-model energy of the past augmented with the
  future segment nodes (stages.anticipation.augmented). Drawing particles from the proposal q
  and weighting them by exp(E / T) targets this same distribution.
The current segment is only partly observed, so its label is uncertain: the chain methods start
from its CURRENT_LABELS most likely sub-activities given the past's other labels (`current_labels`),
each with its CRF probability, so that the futures differ from the first future frame on. A current
segment the CRF labels null is taken to end at the observed frame (null is never anticipated: the
future starts with what follows it), as is one known to be complete.
Each segment's affordance per object is the table's most likely one given the object's type,
its hand contact at the last observed frame (held on: future frames repeat the last one), its
previous affordance and the segment's sub-activity.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from schemas.vocab import SUB_ACTIVITIES
from stages.anticipation.augmented import FutureEnergy
from stages.anticipation.hypotheses import NULL_SUB_ACTIVITY, Hypothesis, merge_identical
from stages.anticipation.models import TYPE_INDEX, AnticipationModel
from stages.anticipation.motion import MotionModel
from stages.anticipation.observe import ObservedPast
from stages.anticipation.particles import (
    DEFAULT_KEEP,
    DEFAULT_N_PARTICLES,
    PARTICLE_METHODS,
    atcrf,
    full,
    full_no_types,
)
from stages.anticipation.proposal import (
    BEAM_WIDTH,
    CURRENT_LABELS,
    LABEL_BRANCHES,
    Chain,
    Context,
    Proposal,
    current_label_terms,
    current_labels,
    proposed_chains,
)
from stages.crf.graph import type_affordance_mask
from stages.detection.model import DetectionModel
from stages.segmentation.candidates import SegmentationParams

__all__ = [
    "BEAM_WIDTH",
    "CURRENT_LABELS",
    "LABEL_BRANCHES",
    "Chain",
    "Proposal",
    "current_label_terms",
    "current_labels",
]

METHODS = ("chance", "nn_exemplar", "co_occurrence", "markov", "atcrf_discrete", *PARTICLE_METHODS)
DEFAULT_N_HYPOTHESES = 10


def horizon_hypotheses(
    futures: list[tuple], horizons: Sequence[int], n_hypotheses: int
) -> list[tuple[Hypothesis, ...]]:
    """Per horizon the distinct futures' first frames, merged, the n_hypotheses best kept; a
    future is (weight, sub-activities, affordances) and optionally its trajectory (or None)."""
    out = []
    for n in horizons:
        merged = merge_identical(
            [
                Hypothesis(w, sub[:n], aff[:n], None if len(rest) == 0 or rest[0] is None else rest[0][:n])
                for w, sub, aff, *rest in futures
            ]
        )
        out.append(merge_identical(merged[:n_hypotheses]))
    return out


def chain_futures(
    chains: list[Chain], weights: np.ndarray, past: ObservedPast, n_future: int
) -> list[tuple[float, np.ndarray, np.ndarray]]:
    return [(float(w), *c.frames(past.labels.affordance[-1], n_future)) for c, w in zip(chains, weights)]


def chance(past: ObservedPast, ctx: Context, n_future: int, n_hypotheses: int) -> list:
    subs = ctx.rng.permutation([i for i in range(len(SUB_ACTIVITIES)) if i != NULL_SUB_ACTIVITY])
    n = min(n_hypotheses, len(subs))
    mask = type_affordance_mask(past.object_types)
    orders = [ctx.rng.permutation(np.flatnonzero(row)) for row in mask]
    futures = []
    for j in range(n):
        aff = np.array([order[j % len(order)] for order in orders], dtype=np.int64)
        futures.append((1.0, np.full(n_future, subs[j], dtype=np.int64), np.tile(aff, (n_future, 1))))
    return futures


def nn_exemplar(past: ObservedPast, ctx: Context, n_future: int, n_hypotheses: int) -> list:
    m = ctx.model
    query = past.graph.phi_s[-1].astype(np.int64)
    distance = np.abs(m.exemplar_features.astype(np.int64) - query).sum(axis=1)
    nearest = np.argsort(distance, kind="stable")[:n_hypotheses]
    same_session = np.r_[m.exemplar_stop[1:] == m.exemplar_stop[:-1], False]
    ends = np.where(same_session, np.r_[m.exemplar_start[1:], 0], m.exemplar_stop)
    types = np.array([TYPE_INDEX[t] for t in past.object_types], dtype=np.int64)
    current_aff = past.labels.affordance[-1]
    futures = []
    for e in nearest:
        first = ends[e] if ctx.current_ends else m.exemplar_start[e] + past.elapsed
        positions = np.minimum(first + np.arange(n_future), m.exemplar_stop[e] - 1)
        aff = m.frame_aff[positions][:, types]
        aff = np.where(aff >= 0, aff, current_aff[None, :])
        futures.append((1.0 / (1.0 + float(distance[e])), m.frame_sub[positions], aff))
    return futures


def co_occurrence(past: ObservedPast, ctx: Context, n_future: int, n_hypotheses: int) -> list:
    chains = proposed_chains(past, ctx.model, ctx.detection, 1, n_future, ctx.current_ends)
    return chain_futures(chains, np.array([c.probability for c in chains]), past, n_future)


def markov(past: ObservedPast, ctx: Context, n_future: int, n_hypotheses: int) -> list:
    chains = proposed_chains(past, ctx.model, ctx.detection, 2, n_future, ctx.current_ends)
    return chain_futures(chains, np.array([c.probability for c in chains]), past, n_future)


def discrete_scores(
    past: ObservedPast, model: AnticipationModel, detection: DetectionModel, n_future: int, current_ends: bool
) -> tuple[list[Chain], np.ndarray, np.ndarray]:
    """ATCRF-discrete's candidates: the markov chains, their log proposal probabilities and the
    CRF energies of the past augmented with each (weights: exp(log q + E / temperature)). The
    current segment's own terms are in q (`current_labels`), the rest of the augmented graph in E."""
    chains = proposed_chains(past, model, detection, 2, n_future, current_ends)
    t = past.observed_until
    firsts = [(t + 1 + c.remaining, c.lengths[0]) if c.subs else (t + 1, 1) for c in chains]
    pairs = np.array(firsts, dtype=np.int64)
    distinct, index = np.unique(pairs, axis=0, return_inverse=True)
    energy = FutureEnergy(past, detection.thresholds, detection.weights["full"])
    potentials = energy.potentials(energy.first_middles(distinct[:, 0], distinct[:, 1]))
    e = energy.energies(
        index.ravel(), [c.current for c in chains], [c.subs for c in chains], [c.affs for c in chains], potentials
    )
    return chains, np.log([c.probability for c in chains]), e


def atcrf_discrete(past: ObservedPast, ctx: Context, n_future: int, n_hypotheses: int) -> list:
    chains, log_q, e = discrete_scores(past, ctx.model, ctx.detection, n_future, ctx.current_ends)
    log_weight = log_q + e / ctx.model.temperature
    return chain_futures(chains, np.exp(log_weight - log_weight.max()), past, n_future)


FUNCTIONS: dict[str, Callable[[ObservedPast, Context, int, int], list]] = {
    "chance": chance,
    "nn_exemplar": nn_exemplar,
    "co_occurrence": co_occurrence,
    "markov": markov,
    "atcrf_discrete": atcrf_discrete,
    "atcrf": atcrf,
    "full": full,
    "full_no_types": full_no_types,
}


def anticipate(
    method: str,
    past: ObservedPast,
    model: AnticipationModel,
    detection: DetectionModel,
    horizons: Sequence[int],
    rng: np.random.Generator,
    n_hypotheses: int = DEFAULT_N_HYPOTHESES,
    current_ends: bool = False,
    motion: MotionModel | None = None,
    n_particles: int = DEFAULT_N_PARTICLES,
    keep: int = DEFAULT_KEEP,
    segmentation_params: SegmentationParams | None = None,
    segmented_past: ObservedPast | None = None,
) -> list[tuple[Hypothesis, ...]]:
    """The distinct hypotheses of `method` at the past's frame, one tuple per horizon (in future
    frames), best first. `current_ends`: the current segment is known to end at the observed
    frame (the next-segment protocol). The particle methods need the fold's `motion` model and
    draw `n_particles` particles per point, of which the `keep` best are kept; 'full' and
    'full_no_types' segment a past without ground truth with the fold's learnt
    `segmentation_params` (stages.segmentation.training; without them the DP has no length prior
    and cuts the past into many short segments), or take `segmented_past`, the past the online
    loop re-segmented at this point (stages.anticipation.online)."""
    if method in PARTICLE_METHODS and (motion is None or not 1 <= keep <= n_particles):
        raise ValueError(
            f"{method} needs the fold's motion model and 1 <= keep <= n_particles (got "
            f"{'a' if motion is not None else 'no'} motion model, keep {keep}, n_particles {n_particles})"
        )
    if method not in FUNCTIONS:
        raise ValueError(f"unknown anticipation method {method!r} (expected one of {METHODS})")
    if n_hypotheses < 1 or not horizons:
        raise ValueError(f"need n_hypotheses >= 1 and some horizon, got {n_hypotheses} and {list(horizons)}")
    futures = FUNCTIONS[method](
        past,
        Context(model, detection, rng, current_ends, motion, n_particles, keep, segmentation_params, segmented_past),
        max(horizons),
        n_hypotheses,
    )
    return horizon_hypotheses(futures, horizons, n_hypotheses)
