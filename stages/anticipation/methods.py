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
from dataclasses import dataclass

import numpy as np

from schemas.vocab import SUB_ACTIVITIES
from stages.anticipation.augmented import FutureEnergy
from stages.anticipation.hypotheses import NULL_SUB_ACTIVITY, Hypothesis, merge_identical
from stages.anticipation.models import TYPE_INDEX, AnticipationModel, remaining_distribution
from stages.anticipation.observe import ObservedPast
from stages.crf.energy import compute_potentials
from stages.crf.graph import type_affordance_mask
from stages.detection.model import DetectionModel

METHODS = ("chance", "nn_exemplar", "co_occurrence", "markov", "atcrf_discrete")
DEFAULT_N_HYPOTHESES = 10
BEAM_WIDTH = 30  # label chains kept per step of the beam
LABEL_BRANCHES = 4  # next sub-activities tried per chain and step
CURRENT_LABELS = 3  # sub-activities tried for the current segment


@dataclass(frozen=True)
class Chain:
    """A future: the current segment has sub-activity `current` and lasts `remaining` more frames,
    then each future segment j has sub-activity subs[j], affordances affs[j] (K,) and lengths[j]
    frames."""

    current: int
    remaining: int
    subs: tuple[int, ...]
    affs: tuple[tuple[int, ...], ...]
    lengths: tuple[int, ...]
    probability: float

    def covered(self) -> int:
        return self.remaining + sum(self.lengths)

    def frames(self, current_affordances: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(n,) sub-activities and (n, K) affordances of the first n future frames."""
        counts = np.array([self.remaining, *self.lengths], dtype=np.int64)
        sub = np.repeat(np.array([self.current, *self.subs], dtype=np.int64), counts)[:n]
        aff = np.repeat(np.vstack([current_affordances, *[np.asarray(a) for a in self.affs]]), counts, axis=0)[:n]
        return sub, aff.astype(np.int64)


def extended(probability: float, chain: Chain, extension: tuple[int, np.ndarray, int] | None) -> Chain:
    """`chain` with one more future segment (sub-activity, affordances, length) of this probability."""
    if extension is None:
        return chain
    sub, affs, length = extension
    return Chain(
        chain.current,
        chain.remaining,
        (*chain.subs, sub),
        (*chain.affs, tuple(int(x) for x in affs)),
        (*chain.lengths, length),
        probability,
    )


def weighted_median(probabilities: np.ndarray, values: np.ndarray) -> int:
    """The median of a discrete distribution over `values`."""
    cdf = np.cumsum(probabilities) / probabilities.sum()
    return int(values[min(int(np.searchsorted(cdf, 0.5)), len(values) - 1)])


class Proposal:
    """The transition-table beam over future chains (co_occurrence, markov, atcrf_discrete)."""

    def __init__(self, past: ObservedPast, model: AnticipationModel, order: int):
        self.model = model
        self.order = order
        self.any_contact = int(past.contact[-1].any())
        self.contact = past.contact[-1].astype(np.int64)
        self.types = np.array([TYPE_INDEX[t] for t in past.object_types], dtype=np.int64)
        self.objects = np.arange(len(self.types))
        self._lengths: dict[int, int] = {}
        self._affordances: dict[tuple[int, ...], np.ndarray] = {}

    def length(self, sub: int) -> int:
        """A segment's length in frames: the duration model's median."""
        if sub not in self._lengths:
            d = self.model.duration[sub]
            self._lengths[sub] = weighted_median(d[1:], np.arange(1, len(d)))
        return self._lengths[sub]

    def remaining(self, sub: int, elapsed: int) -> int:
        """The current segment's remaining frames: the median given the `elapsed` ones."""
        p = remaining_distribution(self.model.duration[sub], elapsed)
        return weighted_median(p, np.arange(len(p)))

    def next_subs(self, before: int | None, last: int) -> tuple[np.ndarray, np.ndarray]:
        m = self.model
        if self.order == 2 and before is not None:
            p = m.sub_second[self.any_contact, before, last]
        else:
            p = m.sub_first[self.any_contact, last]
        top = np.argsort(-p, kind="stable")[:LABEL_BRANCHES]
        return top, p[top]

    def affordances(self, previous: tuple[int, ...]) -> np.ndarray:
        """(K2, K): each object's most likely affordance for every next sub-activity."""
        if previous not in self._affordances:
            p = self.model.aff_typed[self.types, self.contact, np.asarray(previous, dtype=np.int64)]  # (K, K2, K1)
            self._affordances[previous] = np.argmax(p, axis=-1).T
        return self._affordances[previous]

    def chains(self, past: ObservedPast, n_future: int, currents: list[tuple[int, float]], ended: bool) -> list[Chain]:
        """The BEAM_WIDTH most probable chains covering `n_future` frames, best first, from the
        current segment's sub-activities and their probabilities `currents` (`current_labels`)."""
        sub = past.labels.sub_activity
        before = int(sub[-2]) if len(sub) > 1 else None
        current_aff = tuple(int(a) for a in past.labels.affordance[-1])
        beam = [Chain(c, 0 if ended else self.remaining(c, past.elapsed), (), (), (), p) for c, p in currents]
        while any(c.covered() < n_future for c in beam):
            # candidates as (probability, chain, extension or None); Chains built for the kept only
            grown: list[tuple[float, Chain, tuple[int, np.ndarray, int] | None]] = []
            for c in beam:
                if c.covered() >= n_future:
                    grown.append((c.probability, c, None))
                    continue
                last = c.subs[-1] if c.subs else c.current
                previous = c.subs[-2] if len(c.subs) > 1 else (c.current if c.subs else before)
                affs = self.affordances(c.affs[-1] if c.affs else current_aff)
                for s, p in zip(*self.next_subs(previous, last)):
                    grown.append((c.probability * float(p), c, (int(s), affs[s], self.length(int(s)))))
            order = sorted(range(len(grown)), key=lambda i: -grown[i][0])
            beam = [extended(*grown[i]) for i in order[:BEAM_WIDTH]]
        return beam


def current_label_terms(past: ObservedPast, detection: DetectionModel) -> np.ndarray:
    """(K2,) the terms of the full CRF's energy that the current segment's sub-activity enters,
    the past's other labels fixed at their MAP: its node term, its edges to the objects' MAP
    affordances and the temporal edge from the previous segment."""
    pot = compute_potentials(past.graph, detection.weights["full"])
    last = past.n_segments - 1
    terms = pot.node_s[last] + pot.pair_so[last, np.arange(past.n_objects), past.labels.affordance[last]].sum(axis=0)
    if last > 0:
        terms = terms + pot.temp_s[last - 1, past.labels.sub_activity[last - 1]]
    return terms


def current_labels(
    past: ObservedPast, detection: DetectionModel, temperature: float, ended: bool
) -> list[tuple[int, float]]:
    """The current segment's CURRENT_LABELS most likely sub-activities, with probabilities
    exp(terms / temperature) normalised over the non-null ones (`current_label_terms`); the MAP
    label comes first (no other label raises the energy). An ended segment keeps its MAP label."""
    if ended:
        return [(int(past.labels.sub_activity[-1]), 1.0)]
    candidates = np.flatnonzero(np.arange(len(SUB_ACTIVITIES)) != NULL_SUB_ACTIVITY)
    scores = current_label_terms(past, detection)[candidates] / temperature
    p = np.exp(scores - scores.max())
    p /= p.sum()
    top = np.argsort(-p, kind="stable")[:CURRENT_LABELS]
    return [(int(candidates[i]), float(p[i])) for i in top]


def proposed_chains(
    past: ObservedPast,
    model: AnticipationModel,
    detection: DetectionModel,
    order: int,
    n_future: int,
    current_ends: bool,
) -> list[Chain]:
    """The transition-table beam's chains from the current segment's likely labels (`current_labels`)."""
    ended = current_ends or int(past.labels.sub_activity[-1]) == NULL_SUB_ACTIVITY
    currents = current_labels(past, detection, model.temperature, ended)
    return Proposal(past, model, order).chains(past, n_future, currents, ended)


def horizon_hypotheses(
    futures: list[tuple[float, np.ndarray, np.ndarray]], horizons: Sequence[int], n_hypotheses: int
) -> list[tuple[Hypothesis, ...]]:
    """Per horizon the distinct futures' first frames, merged, the n_hypotheses best kept."""
    out = []
    for n in horizons:
        merged = merge_identical([Hypothesis(w, sub[:n], aff[:n]) for w, sub, aff in futures])
        out.append(merge_identical(merged[:n_hypotheses]))
    return out


def chain_futures(
    chains: list[Chain], weights: np.ndarray, past: ObservedPast, n_future: int
) -> list[tuple[float, np.ndarray, np.ndarray]]:
    return [(float(w), *c.frames(past.labels.affordance[-1], n_future)) for c, w in zip(chains, weights)]


@dataclass(frozen=True)
class Context:
    """What every method may use besides the past."""

    model: AnticipationModel
    detection: DetectionModel
    rng: np.random.Generator
    current_ends: bool  # the current segment is known to end at the observed frame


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
) -> list[tuple[Hypothesis, ...]]:
    """The distinct hypotheses of `method` at the past's frame, one tuple per horizon (in future
    frames), best first. `current_ends`: the current segment is known to end at the observed
    frame (the next-segment protocol)."""
    if method not in FUNCTIONS:
        raise ValueError(f"unknown anticipation method {method!r} (expected one of {METHODS})")
    if n_hypotheses < 1 or not horizons:
        raise ValueError(f"need n_hypotheses >= 1 and some horizon, got {n_hypotheses} and {list(horizons)}")
    futures = FUNCTIONS[method](past, Context(model, detection, rng, current_ends), max(horizons), n_hypotheses)
    return horizon_hypotheses(futures, horizons, n_hypotheses)
