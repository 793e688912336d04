"""Online detection of the past (paper Table 3; ../shared/ANTICIPATION.md's protocol).

With the ground-truth segmentation, each segment is labelled at its last frame e, from positions
0..e only (stages.anticipation.observe, the segment known to end there), and its labels are final
from then on:
- 'full', without anticipation: the fold's full CRF over the past (its exact MAP), the ended
  segment's labels kept;
- with anticipation (`joint_labels`): the MAP of the past graph with the weighted futures of the
  next segment joined in. A future's own terms do not depend on the past's labels; what does is
  the temporal edge from the ended segment into the future's first segment, so its terms,
  averaged over the futures' normalised weights (the expected energy of the augmented graph),
  are added to the ended segment's node terms and the whole past is labelled again.
  `NextSegmentFutures` is what a method hands over: 'atcrf_discrete' builds them from part 1's
  discrete futures (`discrete_futures`), 'atcrf' from the ATCRF particles of the next segment
  (`particle_futures`); each builder is registered in `FUTURES`.
A segment that ends before every object has been seen in 3D is not labelled (an unseen object
has no features) and not scored.

Scoring (`scored_rows`): at each anticipation point t (stages.anticipation.online.
anticipation_points), the three most recent labelled segments that ended before t (the one
holding t is the current segment), each counted once per point, as in the paper.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from schemas.vocab import AFFORDANCES, SUB_ACTIVITIES
from stages.anticipation.augmented import FutureEnergy
from stages.anticipation.methods import current_label_terms, discrete_scores
from stages.anticipation.models import AnticipationModel
from stages.anticipation.motion import MotionModel
from stages.anticipation.observe import ObservedPast, observe
from stages.anticipation.online import all_objects_placed, check_inputs, point_seed
from stages.anticipation.particles import DEFAULT_KEEP, DEFAULT_N_PARTICLES, atcrf
from stages.anticipation.proposal import Context, Proposal
from stages.anticipation.truth import frame_truth
from stages.crf.energy import compute_potentials
from stages.crf.graph import Labels, allowed_from_types
from stages.crf.inference import infer
from stages.detection.model import DetectionModel
from stages.session import Session

WITHOUT_ANTICIPATION = "full"
RECENT_SEGMENTS = 3


@dataclass(frozen=True)
class NextSegmentFutures:
    """F weighted futures of the segment after a just-ended one, as the joint labelling needs
    them: their normalised weights and the temporal-edge terms from each label of the ended
    segment into each future's first segment (K objects)."""

    weights: np.ndarray  # (F,) summing to 1 (or F = 0)
    temporal_sub: np.ndarray  # (F, K2): temp_s[edge, sub-activity of the ended segment, the future's]
    temporal_aff: np.ndarray  # (F, K, K1): temp_o[edge, object, its affordance in the ended segment, the future's]

    def expected_terms(self) -> tuple[np.ndarray, np.ndarray]:
        """(K2,) and (K, K1): the temporal terms averaged over the futures' weights."""
        return (
            np.einsum("f,fs->s", self.weights, self.temporal_sub),
            np.einsum("f,fka->ka", self.weights, self.temporal_aff),
        )


def joint_labels(past: ObservedPast, detection: DetectionModel, futures: NextSegmentFutures) -> Labels:
    """The MAP labels of the past graph plus the futures' expected temporal terms on its last
    segment (module docstring); without futures, the past's own MAP labels."""
    sub_terms, aff_terms = futures.expected_terms()
    if futures.temporal_aff.shape[1:] not in ((past.n_objects, len(AFFORDANCES)), (0, len(AFFORDANCES))):
        raise ValueError(
            f"session {past.session_id} at {past.observed_until}: futures for {futures.temporal_aff.shape[1]} "
            f"objects, the past has {past.n_objects}"
        )
    s = past.n_segments
    sub = np.zeros((s, len(SUB_ACTIVITIES)))
    aff = np.zeros((s, past.n_objects, len(AFFORDANCES)))
    sub[-1] = sub_terms
    if past.n_objects:
        aff[-1] = aff_terms
    potentials = compute_potentials(past.graph, detection.weights["full"]).plus_unary(sub, aff)
    return infer(potentials, allowed_from_types(past.graph)).labels


def temporal_futures(
    past: ObservedPast,
    detection: DetectionModel,
    weights: np.ndarray,
    lengths: np.ndarray,
    subs: np.ndarray,
    affs: np.ndarray,
) -> NextSegmentFutures:
    """The futures whose first segments start after the observed frame with these lengths (F,),
    sub-activities (F,) and affordances (F, K), weighted by `weights` (normalised here): their
    temporal edges' terms from the augmented graph's potentials (stages.anticipation.augmented,
    the future's frames repeating the last observed one)."""
    energy = FutureEnergy(past, detection.thresholds, detection.weights["full"])
    starts = np.full(len(lengths), past.observed_until + 1, dtype=np.int64)
    middles, rows = np.unique(energy.first_middles(starts, np.asarray(lengths, dtype=np.int64)), return_inverse=True)
    pot = energy.potentials(middles)
    rows = rows.ravel()  # the temporal row of each future's edge into its first segment
    subs = np.asarray(subs, dtype=np.int64)
    affs = np.asarray(affs, dtype=np.int64).reshape(len(subs), past.n_objects)
    objects = np.arange(past.n_objects)
    return NextSegmentFutures(
        weights=weights / weights.sum(),
        temporal_sub=pot.temp_s[rows, :, subs],
        temporal_aff=pot.temp_o[rows[:, None], objects[None, :], :, affs],
    )


def ended_as(past: ObservedPast, c: int) -> ObservedPast:
    """The past with its ended segment labelled `c`."""
    sub = past.labels.sub_activity.copy()
    sub[-1] = c
    return replace(past, labels=Labels(sub, past.labels.affordance))


def discrete_futures(
    past: ObservedPast,
    model: AnticipationModel,
    detection: DetectionModel,
    rng: np.random.Generator,
    motion: MotionModel | None = None,
) -> NextSegmentFutures:
    """ATCRF-discrete's futures of the next segment: for every sub-activity c the ended segment may
    take, part 1's discrete futures from c (stages.anticipation.methods.discrete_scores, the
    segment known to end), pooled with weights exp(own(c) / T) q(f | c) exp(E(c, f) / T), own(c)
    the CRF terms of c given the past's other labels (methods.current_label_terms): the joint
    posterior over (c, future) on the beams, so that the futures do not all follow the MAP label.
    The discrete futures draw nothing and move nothing, so `rng` and `motion` are unused."""
    own = current_label_terms(past, detection)
    chains, log_weights = [], []
    for c in np.flatnonzero(allowed_from_types(past.graph).sub_activity[-1]):
        found, log_q, energies = discrete_scores(ended_as(past, int(c)), model, detection, 1, current_ends=True)
        chains += found
        log_weights.append((own[c] + energies) / model.temperature + log_q)
    log_weight = np.concatenate(log_weights)
    return temporal_futures(
        past,
        detection,
        np.exp(log_weight - log_weight.max()),
        np.array([c.lengths[0] for c in chains]),
        np.array([c.subs[0] for c in chains]),
        np.array([c.affs[0] for c in chains]),
    )


def particle_futures(
    past: ObservedPast,
    model: AnticipationModel,
    detection: DetectionModel,
    rng: np.random.Generator,
    motion: MotionModel | None = None,
) -> NextSegmentFutures:
    """ATCRF's futures of the next segment: for every sub-activity c the ended segment may take,
    the kept particles of 'atcrf' from c (stages.anticipation.particles, the segment known to
    end; DEFAULT_N_PARTICLES drawn, DEFAULT_KEEP kept), pooled with weights p(c) w(f | c):
    p(c) proportional to exp(own(c) / T) as in `discrete_futures`, w the particles' normalised
    weights (the particles' own scores, trajectories and all, which hand back no evidence term
    per c). A particle's first segment lasts the beam's median length of its sub-activity (what
    'atcrf' gives it); its temporal edge's terms are those of `temporal_futures`."""
    if motion is None:
        raise ValueError(f"session {past.session_id}: the 'atcrf' futures need the fold's motion model")
    own = current_label_terms(past, detection)
    allowed = np.flatnonzero(allowed_from_types(past.graph).sub_activity[-1])
    prior = np.exp((own[allowed] - own[allowed].max()) / model.temperature)
    weights, subs, affs = [], [], []
    for c, p_c in zip(allowed, prior / prior.sum()):
        ctx = Context(model, detection, rng, True, motion, DEFAULT_N_PARTICLES, DEFAULT_KEEP)
        for weight, sub, aff, _ in atcrf(ended_as(past, int(c)), ctx, 1, DEFAULT_KEEP):
            weights.append(p_c * weight)
            subs.append(int(sub[0]))
            affs.append(aff[0])
    proposal = Proposal(past, model, 2)
    lengths = np.array([proposal.length(s) for s in subs])
    return temporal_futures(past, detection, np.array(weights), lengths, np.array(subs), np.array(affs))


FutureBuilder = Callable[
    [ObservedPast, AnticipationModel, DetectionModel, np.random.Generator, MotionModel | None], NextSegmentFutures
]
FUTURES: dict[str, FutureBuilder] = {"atcrf_discrete": discrete_futures, "atcrf": particle_futures}
ONLINE_METHODS = (WITHOUT_ANTICIPATION, *FUTURES)
PARTICLE_FUTURES = "atcrf"


def segment_labels(
    session: Session,
    detection: DetectionModel,
    model: AnticipationModel,
    methods: Sequence[str] = ONLINE_METHODS,
    seed: int = 0,
    motion: MotionModel | None = None,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per method, each ground-truth segment's online labels (module docstring): sub-activities
    (S,) and affordances (S, K), -1 for a segment that ended before every object was placed;
    `motion`, the fold's motion model, for 'atcrf'."""
    unknown = [m for m in methods if m not in ONLINE_METHODS]
    if unknown:
        raise ValueError(f"unknown online-detection methods {unknown} (expected some of {ONLINE_METHODS})")
    if motion is None and PARTICLE_FUTURES in methods:
        raise ValueError(f"online detection by {PARTICLE_FUTURES!r} needs the fold's motion model")
    check_inputs(session, detection, model, [], "ground_truth", model.rate_hz)
    truth = session.ground_truth
    if truth is None or not truth.segments:
        raise ValueError(f"session {session.info.session_id}: online detection needs labelled segments")
    n, k = len(truth.segments), session.n_objects
    out = {m: (np.full(n, -1, dtype=np.int64), np.full((n, k), -1, dtype=np.int64)) for m in methods}
    placed = all_objects_placed(session)
    for i, segment in enumerate(truth.segments):
        t = int(np.searchsorted(session.frames, segment.end_frame))
        if t < placed or t >= session.n_frames:
            continue
        past = observe(session, t, "ground_truth", detection, model.stride, model.contact_m)
        for method, (sub, aff) in out.items():
            if method == WITHOUT_ANTICIPATION:
                labels = past.labels
            else:
                rng = np.random.default_rng(point_seed(seed, session.info.session_id, f"online:{method}", t))
                labels = joint_labels(past, detection, FUTURES[method](past, model, detection, rng, motion))
            sub[i], aff[i] = labels.sub_activity[-1], labels.affordance[-1]
    return out


def scored_rows(
    session: Session, labels: dict[str, tuple[np.ndarray, np.ndarray]], points: Sequence[int]
) -> dict[str, list]:
    """Columns of schemas.anticipation_tables.ONLINE_DETECTION_SCHEMA but fold and subject: at
    each point, the RECENT_SEGMENTS most recent labelled segments that ended before it, one row
    for the sub-activity (object_index -1) and one per object for its affordance."""
    truth = session.ground_truth
    if truth is None:
        raise ValueError(f"session {session.info.session_id}: online detection needs labelled segments")
    ends = np.searchsorted(session.frames, [s.end_frame for s in truth.segments])
    true_sub, true_aff = frame_truth(truth, session.frames, session.n_objects)
    cols: dict[str, list] = {
        n: []
        for n in ("method", "session_id", "observed_until_frame", "segment", "target", "object_index", "predicted")
    }
    cols["truth"] = []
    for method, (sub, aff) in labels.items():
        for t in points:
            recent = [i for i in np.flatnonzero(ends < t) if sub[i] >= 0][-RECENT_SEGMENTS:]
            for i in recent:
                e = int(ends[i])
                items = [("sub_activity", -1, SUB_ACTIVITIES[sub[i]], SUB_ACTIVITIES[true_sub[e]])]
                items += [
                    ("affordance", j, AFFORDANCES[aff[i, j]], AFFORDANCES[true_aff[e, j]])
                    for j in range(session.n_objects)
                ]
                for target, j, predicted, true in items:
                    row = (method, session.info.session_id, int(t), int(i), target, j, predicted, true)
                    for name, value in zip(cols, row):
                        cols[name].append(value)
    return cols
