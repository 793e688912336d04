"""ATCRF particles (paper section 5.3, Eq. 7-8, Algorithm 1; ANTICIPATION.md pieces 4-5): the
methods 'atcrf', 'full' and 'full_no_types'.

A particle is the past graph (the observed segments and their MAP labels) augmented with future
segments covering the horizon: a label chain drawn from the discrete proposal (the second-order
transition beam of stages.anticipation.proposal, drawn with replacement in proportion to its
probability q), and for its first future segment a moved thing, a target and a trajectory:
- the object the hand holds at the observed frame, if its affordance in that segment has a
  heatmap (stages.anticipation.heatmaps), goes to a target drawn from that heatmap (one heatmap
  per point and (object, affordance, target object), all particles drawn from it);
- else the hand nearer an object with such an affordance reaches for the object's centroid;
- else nothing moves (the future frames repeat the last observed one).
The curve is a sampled Bezier curve of the segment's sub-activity (stages.anticipation.
trajectories) over the segment's frames; the thing waits at its start while the current segment
runs on and stays at the target afterwards. Later future segments are described by a one-frame
segment at the particle's last frame (the scene as the trajectory left it), as ATCRF-discrete
describes every future segment by the last observed frame; a trajectory per later segment is not
drawn.

Score: the full CRF energy of the augmented graph, of which only the future segments' terms and
the temporal edges from the current segment on differ between particles (the current segment's
own terms are in q: stages.anticipation.proposal.current_labels), computed by
stages.anticipation.augmented.chain_energies over a synthetic chain whose rows are every
particle's first future segment, later-segment template and temporal edges; the features come
from one SegmentFeatureBuilder over the particles' frames laid end to end (the same feature code
as observed frames, binned with the fold's thresholds). Weights: p / q with p proportional to
q exp(E / T) (the target of ATCRF-discrete: the proposal's label prior times the CRF), T the
particle temperature chosen on the training fold (stages.anticipation.tuning; it also sets the
current segment's label probabilities in q), i.e. exp(E / T); normalised; the particles grouped by their label chain (a
chain's weight the sum of its particles', its future its best particle's structure and
trajectory), the `keep` best chains kept and their weights normalised again (`kept_chains`);
identical label futures merged (stages.anticipation.hypotheses).

Particles are not carried from one anticipation point to the next: an anticipation at t must not
depend on which points ran before (it is seeded by (seed, session, method, point) alone, so that
anticipating one point, or a session truncated at it, gives the same bytes as the whole loop),
and particles kept from an earlier point would make it depend on them. Each point draws afresh.

'atcrf' uses the past segmentation it is given and one median length per future segment (the
beam's); 'full' samples the future's structure (the current segment's remaining length from the
duration model given the time spent, each future segment's length from the duration model, the
last one stretched to cover the horizon) and, where the past is not segmented by the ground
truth, re-segments the observed prefix by the DP of Eq. 13 under the fold's additive model and
the segmentation terms learnt on the training fold (the length prior, boundary evidence, the
moves' temperature and the vote's weights of stages.segmentation.training, given to
`anticipate`), plus DEFAULT_N_MOVES merge/split moves and the per-frame vote over them
(stages.segmentation: DP + moves); the DP is rerun on the prefix at each point, which gives what
extending its forward table frame by frame would. With a lookback (`resegmented`'s `committed`,
carried by the online loop from the earlier points of the same session) only the recent window of
the prefix is re-segmented and the segments before it keep the labels they were committed with.
'full_no_types' is 'full' with the type-free affordance table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from schemas.vocab import AFFORDANCES
from stages.anticipation.augmented import ChainRows, FutureEnergy, chain_energies, frames_at
from stages.anticipation.heatmaps import GROUP_OF, TARGET_OF, propose_targets, scene_at
from stages.anticipation.hypotheses import NULL_SUB_ACTIVITY
from stages.anticipation.models import remaining_distribution
from stages.anticipation.observe import ObservedPast, observed_past
from stages.anticipation.proposal import Chain, Context, Proposal, current_labels
from stages.anticipation.supports import HANDS, observed_surfaces
from stages.anticipation.trajectories import LEFT_HAND, RIGHT_HAND, future_frames, holding_hand
from stages.crf.energy import compute_potentials
from stages.crf.graph import Labels
from stages.detection.examples import session_graph
from stages.detection.model import DetectionModel
from stages.features.frame import FrameQuantities
from stages.features.segment import RawBlocks, SegmentFeatureBuilder
from stages.segmentation.candidates import SegmentationParams, session_scorer, to_frame_numbers
from stages.segmentation.dp import top_k_segmentations
from stages.segmentation.moves import sampled_moves
from stages.segmentation.vote import vote_labelings
from stages.segments import expand_sampled_segments

PARTICLE_METHODS = ("atcrf", "full", "full_no_types")
DEFAULT_N_PARTICLES = 40
DEFAULT_KEEP = 20
DEFAULT_N_MOVES = 4  # merge/split chain states voted with the DP's best ('full')
BLOCK_NUMBERING = 10**7  # frame numbers of the particles' frames laid end to end: block b from b * this


@dataclass(frozen=True)
class Particle:
    """A label chain, the thing its first future segment moves (an object index, RIGHT_HAND or
    LEFT_HAND; None when nothing moves) and that thing's position per future frame."""

    chain: Chain
    mover: int | None
    path: np.ndarray  # (remaining + first length + later frames, 3)
    log_share: float  # log(q(chain) / particles drawn of it): p / q' = this times exp(E / T)


Segments = tuple[tuple[int, int], ...]


def voted_segments(
    frames: FrameQuantities,
    detection: DetectionModel,
    params: SegmentationParams,
    label: Callable[[Segments], np.ndarray],
    builder: SegmentFeatureBuilder | None = None,
) -> Segments:
    """The positions (1..n) of the observed prefix `frames` segmented by the DP's best under the
    fold's additive model and the segmentation terms `params` learnt on the training fold (length
    prior, boundary evidence), and `params.n_moves` states of a merge/split chain from it at the
    learnt temperature, each labelled (S, 1 + K) by the full model (`label`, called once per
    distinct segmentation), voted per frame with the learnt votes (the DP's best first, so that
    it breaks ties); `builder`: a feature builder of `frames` to share."""
    scorer = session_scorer(frames, detection, params, builder)
    (best,) = top_k_segmentations(scorer.n_positions, scorer, max_length=scorer.max_length, top_k=1)
    moved = sampled_moves(
        best.segments,
        scorer,
        scorer.n_positions,
        scorer.max_length,
        params.n_moves,
        params.temperature,
        seed=params.seed,
    )
    candidates = [
        segments_key(expand_sampled_segments(s, scorer.sampled_frames, frames.n_frames))
        for s in [best.segments, *moved]
    ]
    labels: dict[Segments, np.ndarray] = {}
    for c in candidates:
        if c not in labels:
            labels[c] = label(c)
    weights = [params.votes.dp_best] + [1.0] * len(moved)
    _, segments, _ = vote_labelings([(c, labels[c]) for c in candidates], frames.n_frames, weights)
    return segments_key(segments)


def segments_key(segments) -> Segments:
    return tuple((int(a), int(b)) for a, b in segments)


@dataclass(frozen=True)
class Committed:
    """The segments of a session's past that the online re-segmentation has committed: positions
    (0-based, inclusive, contiguous from 0) and the labels they were committed with."""

    starts: np.ndarray  # (C,)
    ends: np.ndarray  # (C,)
    labels: Labels

    @property
    def until(self) -> int:
        """The first position not committed (0 when nothing is)."""
        return int(self.ends[-1]) + 1 if len(self.ends) else 0


NOTHING_COMMITTED = Committed(
    np.zeros(0, dtype=np.int64),
    np.zeros(0, dtype=np.int64),
    Labels(np.zeros(0, dtype=np.int64), np.zeros((0, 0), dtype=np.int64)),
)


def resegmented(
    past: ObservedPast,
    detection: DetectionModel,
    params: SegmentationParams,
    contact_m: float,
    committed: Committed = NOTHING_COMMITTED,
) -> ObservedPast:
    """The past re-segmented online (`resegment`), or as it is when it has the ground truth's."""
    if past.segmentation == "ground_truth":
        return past
    return resegment(past.session_id, past.frames, detection, params, contact_m, committed)


def resegment(
    session_id: str,
    prefix: FrameQuantities,
    detection: DetectionModel,
    params: SegmentationParams,
    contact_m: float,
    committed: Committed = NOTHING_COMMITTED,
) -> ObservedPast:
    """The past of the frame quantities of positions 0..t, `prefix`, segmented online
    (`voted_segments`).

    Only the window of positions from `committed.until` to t is re-segmented: the DP, the moves
    and each candidate's CRF labels see the window's frames alone (its first segment starts the
    chain, as if nothing came before: the CRF is not conditioned on the committed labels, which
    keeps each candidate's inference over the window only). The result is the committed segments
    with their committed labels followed by the window's voted segments and their labels; its
    features and graph are those of all its segments over the whole prefix (so the temporal edge
    from the last committed segment into the window is there for the methods). With nothing
    committed this is the whole prefix re-segmented. Each candidate is labelled as the observed
    past of its segmentation (the labels `label_candidate` gives), the voted one's kept when it
    is a candidate, all from one feature builder of the window."""
    start = committed.until
    frames = prefix if start == 0 else frames_at(prefix, np.arange(start, prefix.n_frames))
    builder = SegmentFeatureBuilder(frames, params.feature_stride)
    pasts: dict[Segments, ObservedPast] = {}

    def past_of(c: Segments) -> ObservedPast:
        if c not in pasts:
            segments = list(to_frame_numbers(c, frames))
            pasts[c] = observed_past(
                session_id, "dp_moves", frames, segments, detection, params.feature_stride, contact_m, builder
            )
        return pasts[c]

    def label(c: Segments) -> np.ndarray:
        found = past_of(c).labels
        return np.concatenate([found.sub_activity[:, None], found.affordance], axis=1)

    window = past_of(voted_segments(frames, detection, params, label, builder))
    if start == 0:
        return window
    numbers = prefix.frame_numbers
    bounds = np.r_[np.c_[committed.starts, committed.ends], np.c_[window.starts, window.ends] + start]
    labels = Labels(
        np.r_[committed.labels.sub_activity, window.labels.sub_activity],
        np.concatenate([committed.labels.affordance, window.labels.affordance]),
    )
    segments = [(int(numbers[a]), int(numbers[b])) for a, b in bounds]
    return observed_past(
        session_id, "dp_moves", prefix, segments, detection, params.feature_stride, contact_m, labels=labels
    )


def committed_at(past: ObservedPast, committed: Committed, lookback: int) -> Committed:
    """What is committed after the point of the re-segmented `past` (`resegmented` with
    `committed`): its segments that ended more than `lookback` frames before its observed frame,
    never the current one, with their labels; the committed ones stay so."""
    n = int(np.count_nonzero(past.ends[:-1] < past.observed_until - lookback))
    if n <= len(committed.ends):
        return committed
    return Committed(
        past.starts[:n].copy(), past.ends[:n].copy(), Labels(past.labels.sub_activity[:n], past.labels.affordance[:n])
    )


def sampled_structure(chain: Chain, proposal: Proposal, elapsed: int, ended: bool, n_future: int, rng) -> Chain:
    """`chain` with its current segment's remaining length and its segments' lengths drawn from the
    duration model (the last segment stretched to cover `n_future` frames)."""
    duration = proposal.model.duration
    remaining = 0
    if not ended:
        p = remaining_distribution(duration[chain.current], elapsed)
        remaining = int(rng.choice(len(p), p=p / p.sum()))
    lengths = [
        int(rng.choice(np.arange(1, duration.shape[1]), p=duration[s, 1:] / duration[s, 1:].sum())) for s in chain.subs
    ]
    short = n_future - remaining - sum(lengths)
    if short > 0:
        if lengths:
            lengths[-1] += short
        else:
            remaining += short
    return replace(chain, remaining=remaining, lengths=tuple(lengths))


def mover_of(chain: Chain, past: ObservedPast) -> tuple[str, int, str, int | None] | None:
    """What the chain's first future segment moves (module docstring): ('object', the held object,
    its affordance, the target object or None) or ('hand', the object reached for, its
    affordance, None); None when nothing moves."""
    if not chain.subs:
        return None
    names = [AFFORDANCES[a] for a in chain.affs[0]]
    candidates = [k for k, name in enumerate(names) if name in GROUP_OF]
    held = [k for k in candidates if past.contact[-1, k]]
    if held:
        k = held[0]
        wanted = TARGET_OF.get(names[k])
        targets = [j for j, name in enumerate(names) if name == wanted and j != k]
        return ("object", k, names[k], targets[0] if targets else None)
    if candidates:
        return ("hand", candidates[0], names[candidates[0]], None)
    return None


def path_of(chain: Chain, start: np.ndarray, curve: np.ndarray) -> np.ndarray:
    """The mover's positions per future frame: at `start` while the current segment runs on, on
    `curve` (rows 1..) over the first future segment, then at its end for the second segment (at
    least two frames, for the later segments' template)."""
    return np.vstack(
        [np.repeat(start[None], chain.remaining, axis=0), curve[1:], np.repeat(curve[-1:], later_frames(chain), axis=0)]
    )


def later_frames(chain: Chain) -> int:
    """Frames a particle's future has after its first segment: its second segment's, at least two
    (the later segments' template)."""
    return max(chain.lengths[1] if len(chain.lengths) > 1 else 0, 2)


def draw_particles(
    past: ObservedPast,
    chains: list[Chain],
    proposal: Proposal,
    ctx: Context,
    n_future: int,
    sample_structure: bool,
    ended: bool,
) -> list[Particle]:
    """`ctx.n_particles` particles: chains drawn in proportion to their probability, then (with
    `sample_structure`) their lengths, then the targets of every (mover) heatmap, then the curves."""
    assert ctx.motion is not None
    rng, motion, t = ctx.rng, ctx.motion, past.observed_until
    q = np.array([c.probability for c in chains])
    q = q / q.sum()
    # every chain of the beam once, the rest in proportion to q (ctx.n_particles >= the beam's size)
    extra = rng.choice(len(chains), size=max(ctx.n_particles - len(chains), 0), p=q)
    index = np.sort(np.r_[np.arange(len(chains)), extra], kind="stable")[: ctx.n_particles]
    drawn = [chains[i] for i in index]
    shares = np.log(q[index] / np.bincount(index, minlength=len(chains))[index])
    if sample_structure:
        drawn = [sampled_structure(c, proposal, past.elapsed, ended, n_future, rng) for c in drawn]
    movers = [mover_of(c, past) for c in drawn]
    keys: list[tuple[str, int, str, int | None]] = list(dict.fromkeys(m for m in movers if m is not None))
    targets: dict[tuple, list[np.ndarray]] = {}
    surfaces = observed_surfaces(past.frames, t, motion.contact_m) if any(k[0] == "object" for k in keys) else None
    for kind, k, affordance, target_object in keys:
        heat = (kind, k, affordance, target_object)
        count = movers.count(heat)
        if kind == "object":
            assert surfaces is not None
            scene = scene_at(past.frames, t, surfaces, target_object)
            found, _, _ = propose_targets(motion.potentials, affordance, scene, past.frames.centroids[t, k], count, rng)
            targets[heat] = list(found)
        else:
            targets[heat] = [past.frames.centroids[t, k]] * count
    out = []
    for chain, key, share in zip(drawn, movers, shares.tolist()):
        if key is None:
            out.append(Particle(chain, None, np.empty((0, 3)), share))
            continue
        kind, k, _, _ = key
        if kind == "object":
            mover, start = k, past.frames.centroids[t, k]
        else:
            hand = holding_hand(past.frames, k, t)
            mover, start = (RIGHT_HAND if hand == HANDS[0] else LEFT_HAND), past.frames.joints[t, hand]
        curve = motion.trajectories.sample(chain.subs[0], start, targets[key].pop(0), chain.lengths[0], rng)
        out.append(Particle(chain, mover, path_of(chain, start, curve), share))
    return out


def laid_end_to_end(blocks: list[FrameQuantities]) -> FrameQuantities:
    """The frames of `blocks` one after the other, block b numbered from b * BLOCK_NUMBERING."""
    out: dict[str, Any] = {}
    for f in fields(blocks[0]):
        value = getattr(blocks[0], f.name)
        out[f.name] = np.concatenate([getattr(b, f.name) for b in blocks]) if isinstance(value, np.ndarray) else value
    out["frame_numbers"] = np.concatenate([b.frame_numbers + i * BLOCK_NUMBERING for i, b in enumerate(blocks)])
    return FrameQuantities(**out)


def particle_energies(past: ObservedPast, particles: list[Particle], detection: DetectionModel) -> np.ndarray:
    """The energy of each particle's future (module docstring); 0 for one without future segments."""
    energy = FutureEnergy(past, detection.thresholds, detection.weights["full"])
    scored = [i for i, p in enumerate(particles) if p.chain.subs]
    out = np.zeros(len(particles))
    if not scored:
        return out
    n = len(scored)
    # no feature reads a frame before the current segment's middle (the temporal edge into the
    # first future segment starts there): each block starts at it, position 0, `now` the observed
    # frame's position in it
    start = energy.origin + energy.current_middle
    now = energy.now - energy.current_middle
    chains = [particles[i].chain for i in scored]
    spans = np.array([c.remaining + c.lengths[0] + later_frames(c) for c in chains], dtype=np.int64)
    still = [k for k, i in enumerate(scored) if particles[i].mover is None]
    # where nothing moves every particle sees the same frames (the last observed one repeated):
    # one block, as long as the longest of theirs, read by all of them
    blocks = [frames_at(past.frames, np.arange(start, past.frames.n_frames + spans[still].max()))] if still else []
    offsets = np.zeros(n, dtype=np.int64)
    offset = blocks[0].n_frames if still else 0
    for k, i in enumerate(scored):
        p = particles[i]
        if p.mover is not None:
            blocks.append(future_frames(past.frames, p.path, p.mover, start=start))
            offsets[k] = offset
            offset += blocks[-1].n_frames
    remaining = np.array([c.remaining for c in chains], dtype=np.int64)
    first_start = offsets + now + 1 + remaining
    first_end = offsets + now + remaining + np.array([c.lengths[0] for c in chains], dtype=np.int64)
    last = offsets + now + spans
    builder = SegmentFeatureBuilder(laid_end_to_end(blocks), energy.stride)
    seg = builder.sample(np.r_[first_start, last], np.r_[first_end, last])  # first segments, then templates
    middles = seg.middles
    second_start = first_end + 1
    second_end = offsets + now + remaining + np.array([sum(c.lengths[:2]) for c in chains], dtype=np.int64)
    second = builder.sample(second_start, np.minimum(np.maximum(second_end, second_start), last)).middles
    earlier = np.r_[offsets, middles[:n], last - 1]
    later = np.r_[middles[:n], second, last]
    b = energy.base.arrays
    pad = np.r_[np.arange(n, 2 * n), np.arange(n, 2 * n)]  # node rows 1.. = first segments, templates, templates again
    nodes = RawBlocks(
        object=np.concatenate([b.object[:1], builder.object_nodes(seg)[np.r_[np.arange(n), pad]]]),
        skeleton=np.concatenate([b.skeleton[:1], builder.skeleton_nodes(seg)[np.r_[np.arange(n), pad]]]),
        object_object=np.concatenate([b.object_object[:1], builder.object_object_edges(seg)[np.r_[np.arange(n), pad]]]),
        skeleton_object=np.concatenate(
            [b.skeleton_object[:1], builder.skeleton_object_edges(seg)[np.r_[np.arange(n), pad]]]
        ),
        temporal_object=builder.temporal_object_edges(earlier, later),
        temporal_skeleton=builder.temporal_skeleton_edges(earlier, later),
    )
    rows = np.r_[0, np.ones(3 * n, dtype=np.int64)]
    keys = {
        name: getattr(energy.base, name)[rows]
        for name in ("start_frames", "end_frames", "middle_frames", "n_sampled", "centroid_imputed_fraction")
    }
    features = replace(energy.base, arrays=nodes, **keys)
    pot = compute_potentials(session_graph(features, detection.thresholds, False), detection.weights["full"])
    j = np.arange(n, dtype=np.int64)
    out[scored] = chain_energies(
        pot,
        [c.current for c in chains],
        energy.current_affordances,
        [c.subs for c in chains],
        [c.affs for c in chains],
        ChainRows(1 + j, 1 + n + j, j, n + j, 2 * n + j),
    )
    return out


def kept_chains(particles: list[Particle], weights: np.ndarray, keep: int) -> list[tuple[float, int]]:
    """(weight, particle index) of the `keep` best label chains: the particles grouped by their
    chain's labels (current sub-activity, future sub-activities and affordances), a group's weight
    the sum of its particles' and its future the structure and trajectory of its best particle;
    weights normalised over the kept groups. Keeping particles rather than label chains would let
    copies of a few chains that differ only in their sampled lengths or trajectories fill the kept
    set and the top 3 ("the three best distinct particles") with one label future in three timings."""
    order = np.argsort(-weights, kind="stable")
    groups: dict[tuple, list[int]] = {}
    for i in order.tolist():
        c = particles[i].chain
        groups.setdefault((c.current, c.subs, c.affs), []).append(i)
    summed = [(float(weights[members].sum()), members[0]) for members in groups.values()]
    best = sorted(summed, key=lambda x: -x[0])[:keep]  # stable: ties in order of the best particle
    total = sum(w for w, _ in best)
    return [(w / total, i) for w, i in best]


def particle_futures(past: ObservedPast, ctx: Context, n_future: int, typed: bool, sample_structure: bool) -> list:
    """The kept particles' futures (weight, sub-activities, affordances, trajectory or None)."""
    ended = ctx.current_ends or int(past.labels.sub_activity[-1]) == NULL_SUB_ACTIVITY
    temperature = ctx.model.particle_temperature
    currents = current_labels(past, ctx.detection, temperature, ended)
    proposal = Proposal(past, ctx.model, 2, typed)
    chains = proposal.chains(past, n_future, currents, ended)
    particles = draw_particles(past, chains, proposal, ctx, n_future, sample_structure, ended)
    log_w = np.array([p.log_share for p in particles]) + particle_energies(past, particles, ctx.detection) / temperature
    out = []
    for weight, i in kept_chains(particles, np.exp(log_w - log_w.max()), ctx.keep):
        p = particles[i]
        sub, aff = p.chain.frames(past.labels.affordance[-1], n_future)
        trajectory = None
        if p.mover is not None:
            moving = p.chain.remaining + p.chain.lengths[0]
            trajectory = np.vstack([p.path[:moving], np.repeat(p.path[moving - 1 : moving], n_future, axis=0)])[
                :n_future
            ]
        out.append((float(weight), sub, aff, trajectory))
    return out


def atcrf(past: ObservedPast, ctx: Context, n_future: int, n_hypotheses: int) -> list:
    return particle_futures(past, ctx, n_future, typed=True, sample_structure=False)


def online_params(learnt: SegmentationParams | None, stride: int, seed: int) -> SegmentationParams:
    """The segmentation 'full' re-segments a past with: the fold's learnt terms (none when there
    are none), DEFAULT_N_MOVES moves, the fold's feature stride and `seed` for the moves."""
    base = learnt if learnt is not None else SegmentationParams()
    return replace(base, top_k=1, n_moves=DEFAULT_N_MOVES, feature_stride=stride, seed=seed)


def full_past(past: ObservedPast, ctx: Context) -> ObservedPast:
    """The past as 'full' sees it: the one the online loop re-segmented at this point
    (`ctx.segmented_past`), or else the whole prefix re-segmented with a seed from the rng."""
    if ctx.segmented_past is not None:
        return ctx.segmented_past
    params = online_params(ctx.segmentation, ctx.model.stride, int(ctx.rng.integers(2**31)))
    return resegmented(past, ctx.detection, params, ctx.model.contact_m)


def full(past: ObservedPast, ctx: Context, n_future: int, n_hypotheses: int) -> list:
    return particle_futures(full_past(past, ctx), ctx, n_future, typed=True, sample_structure=True)


def full_no_types(past: ObservedPast, ctx: Context, n_future: int, n_hypotheses: int) -> list:
    return particle_futures(full_past(past, ctx), ctx, n_future, typed=False, sample_structure=True)
