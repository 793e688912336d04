"""The discrete proposal shared by the chain methods and the particles: the transition-table beam
over future label chains (`Proposal`) from the current segment's likely labels (`current_labels`),
and what every method may use besides the past (`Context`). See stages.anticipation.methods."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.vocab import SUB_ACTIVITIES
from stages.anticipation.hypotheses import NULL_SUB_ACTIVITY
from stages.anticipation.models import TYPE_INDEX, AnticipationModel, remaining_distribution
from stages.anticipation.motion import MotionModel
from stages.anticipation.observe import ObservedPast
from stages.crf.energy import compute_potentials
from stages.detection.model import DetectionModel
from stages.segmentation.candidates import SegmentationParams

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

    def __init__(self, past: ObservedPast, model: AnticipationModel, order: int, typed: bool = True):
        self.model = model
        self.order = order
        self.typed = typed  # the affordance table given the object's type, or the type-free one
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
            last = np.asarray(previous, dtype=np.int64)
            if self.typed:
                p = self.model.aff_typed[self.types, self.contact, last]  # (K, K2, K1)
            else:
                p = self.model.aff_free[self.contact, last]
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
    typed: bool = True,
) -> list[Chain]:
    """The transition-table beam's chains from the current segment's likely labels (`current_labels`)."""
    ended = current_ends or int(past.labels.sub_activity[-1]) == NULL_SUB_ACTIVITY
    currents = current_labels(past, detection, model.temperature, ended)
    return Proposal(past, model, order, typed).chains(past, n_future, currents, ended)


@dataclass(frozen=True)
class Context:
    """What every method may use besides the past."""

    model: AnticipationModel
    detection: DetectionModel
    rng: np.random.Generator
    current_ends: bool  # the current segment is known to end at the observed frame
    motion: MotionModel | None = None  # the particles' potentials and trajectories
    n_particles: int = 0  # particles drawn per point (the particle methods)
    keep: int = 0  # of which the best are kept
    segmentation: SegmentationParams | None = None  # the fold's learnt segmentation terms ('full')
    segmented_past: ObservedPast | None = None  # the past 'full' sees, re-segmented by the online loop
