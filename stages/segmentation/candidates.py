"""One session's segmentations without ground truth (paper section 7.1, Table 1 rows 6-9).

Candidates: the DP's top-k (k = 2) segmentations under the DP scorer, `n_moves` states of a
Metropolis chain of merge/split moves from each (stages.segmentation.moves: segmentations
visited in proportion to exp(DP score / temperature)), and the heuristic segmentations
(graph-based and uniform). Every distinct candidate is labelled by the full model (features of
its segments, exact MAP inference), then the four results of Table 1:

- 'dp': the DP's best segmentation with its full-model labels;
- 'dp_moves': per-frame majority vote over the DP answers and their moves;
- 'heuristic': the same vote over the heuristic candidates;
- 'combined': the vote over all candidates.

The DP scorer (session_scorer): the additive model's node and transition scores
(stages.segmentation.scorer), the boundary evidence's log-odds at every segment start
(stages.segmentation.boundary) and the length prior; choose_scorer_terms learns the evidence
and chooses its weight and the prior on the fold's training sessions.

The vote runs per column (the sub-activity, and each object's affordance), the DP's best first
so that it breaks ties, with weights (VoteWeights: the DP best's votes against 1 for every other
DP answer and move state; the heuristic candidates' share of the DP group's total) chosen with
the chains' temperature on the fold's prior sessions (choose_vote_weights).

Why chains and not random moves: a random merge or split of a DP answer is on average worse than
it and correlated with it, so a vote over such neighbours could not beat the DP's best; the vote
over the chains' states did on the mean of every seed tried (not in every fold). Why a vote and
not the candidate of best full-model energy: energies of segmentations with different numbers of
segments are sums over different numbers of terms, so the best energy mostly picks the candidate
with the most segments. Measured (simulated, with and without the boundary evidence, what was
tried and not kept): bench/RESULTS.md, "Segmentation without ground truth".

Frames here are positions 1..n over the session's frames (FrameQuantities.frame_numbers maps
them to source frame numbers, which the results use).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from schemas.vocab import ACTIVITIES, AFFORDANCES, SUB_ACTIVITIES
from stages.activity.classifier import session_descriptor
from stages.crf.inference import predict
from stages.detection.examples import session_graph
from stages.detection.model import DetectionModel
from stages.evaluation.metrics import classification_scores
from stages.features.frame import FrameQuantities
from stages.features.prefix import AdditiveFeatures
from stages.features.segment import SegmentFeatureBuilder, features_for_segments
from stages.features.stride import DEFAULT_STRIDE
from stages.segmentation.boundary import BoundaryModel, fit_boundary_model_on
from stages.segmentation.dp import DEFAULT_TOP_K, top_k_segmentations
from stages.segmentation.heuristic import heuristic_segmentations
from stages.segmentation.moves import DEFAULT_TEMPERATURE, sampled_moves
from stages.segmentation.scorer import (
    DEFAULT_BOUNDARY_STRIDE,
    AdditiveScorer,
    LengthPrior,
    additive_scorer,
    fit_segment_cost,
    log_normal_lengths,
)
from stages.segmentation.vote import labeling_arrays, vote_labelings
from stages.segments import Segment, expand_sampled_segments, labels_from_segments
from stages.session import Labeling, SegmentLabel

SEGMENTATIONS = ("dp", "dp_moves", "heuristic", "combined")
DEFAULT_N_MOVES = 10  # per DP answer
# Boundary-evidence weights tried on the training fold (1: its log-likelihood scale, 0: none).
BOUNDARY_WEIGHTS = (0.0, 0.5, 1.0, 2.0)
# Votes tried on the training fold (choose_vote_weights): of the DP's best, relative to each other
# DP answer and move (1 each; the plain vote first), and the heuristic candidates' share.
DP_BEST_VOTES = (1.0, 2.0, 4.0, 8.0)
HEURISTIC_SHARES = (0.5, 0.25, 1.0, 0.1)
# Temperatures of the moves' chains tried on the training fold (stages.segmentation.moves).
TEMPERATURES = (0.1, 0.25, 0.5, 1.0)
# Length priors tried on the training fold: (weight, cost) as multiples of the count-matching cost.
PRIOR_GRID = (
    (0.0, 0.5),
    (0.0, 1.0),
    (0.5, 0.0),
    (1.0, 0.0),
    (2.0, 0.0),
    (4.0, 0.0),
    (0.5, 0.25),
    (1.0, 0.25),
    (2.0, 0.25),
)


@dataclass(frozen=True)
class VoteWeights:
    """Votes in the per-frame vote (stages.segmentation.vote): the DP's best candidate has
    `dp_best`, every other DP answer and move 1; in 'combined' the heuristic candidates share
    `heuristic_share` times the DP answers' and moves' total equally (a share, so that what
    the heuristics weigh does not change with the number of moves)."""

    dp_best: float = 1.0
    heuristic_share: float = 0.5


@dataclass(frozen=True)
class SegmentationParams:
    boundary_stride: int = DEFAULT_BOUNDARY_STRIDE
    top_k: int = DEFAULT_TOP_K
    n_moves: int = DEFAULT_N_MOVES
    temperature: float = DEFAULT_TEMPERATURE  # of the moves' chains (chosen on the training fold)
    prior: LengthPrior | None = None  # the DP's length prior (learnt on the training fold)
    boundary: BoundaryModel | None = None  # boundary evidence for the DP (learnt on the training fold)
    boundary_weight: float = 0.0  # its weight in the DP's score (chosen on the training fold)
    votes: VoteWeights = VoteWeights()  # the vote's weights (chosen on the training fold)
    feature_stride: int = DEFAULT_STRIDE
    seed: int = 0


@dataclass(frozen=True)
class Candidate:
    """A candidate segmentation of positions 1..n and its full-model labels."""

    name: str  # e.g. 'dp_1', 'dp_1_move_3', 'fh_rate_c5', 'uniform_50_25'
    group: str  # 'dp', 'moves' or 'heuristic'
    segments: tuple[Segment, ...]
    labels: np.ndarray  # (S, 1 + K): sub-activity index, then each object's affordance index
    energy: float  # full-model energy of the labels


@dataclass(frozen=True)
class SegmentedSession:
    """One of the four results: segments (source frame numbers) and their labels (S, 1 + K)."""

    segments: tuple[Segment, ...]
    labels: np.ndarray


def session_scorer(
    frames: FrameQuantities,
    model: DetectionModel,
    params: SegmentationParams,
    builder: SegmentFeatureBuilder | None = None,
) -> AdditiveScorer:
    """The DP scorer of one session: the fold's additive model, the boundary evidence (its
    log-odds times the weight at every segment start) and the length prior, as `params` has them
    (`builder`: a feature builder of `frames` to share, stages.features.prefix.AdditiveFeatures)."""
    features = AdditiveFeatures(frames, params.feature_stride, builder)
    scorer = additive_scorer(
        features,
        model.thresholds,
        model.weights["additive"],
        frames.object_types,
        params.boundary_stride,
        prior=params.prior,
    )
    if params.boundary is None or params.boundary_weight == 0:
        return scorer
    log_odds = params.boundary.log_odds(frames, scorer.sampled_frames - 1)
    return scorer.with_start_scores(params.boundary_weight * log_odds)


def to_frame_numbers(segments, frames: FrameQuantities) -> tuple[Segment, ...]:
    numbers = frames.frame_numbers
    return tuple((int(numbers[a - 1]), int(numbers[b - 1])) for a, b in segments)


def label_candidate(
    frames: FrameQuantities, segments, model: DetectionModel, feature_stride: int
) -> tuple[np.ndarray, float]:
    """Full-model labels (S, 1 + K) of a segmentation of positions 1..n, and their energy."""
    features = features_for_segments(frames, to_frame_numbers(segments, frames), feature_stride)
    found = predict(session_graph(features, model.thresholds, additive=False), model.weights["full"])
    labels = np.concatenate([found.labels.sub_activity[:, None], found.labels.affordance], axis=1)
    return labels, float(found.energy)


def candidate_segmentations(
    frames: FrameQuantities, scorer: AdditiveScorer, params: SegmentationParams
) -> list[tuple[str, str, list[Segment]]]:
    """(name, group, segments) of every candidate, DP answers first (the best one leading)."""
    n = frames.n_frames
    top = top_k_segmentations(scorer.n_positions, scorer, max_length=scorer.max_length, top_k=params.top_k)

    def expand(positions) -> list[Segment]:
        return expand_sampled_segments(positions, scorer.sampled_frames, n)

    out = [(f"dp_{i + 1}", "dp", expand(r.segments)) for i, r in enumerate(top)]
    for i, r in enumerate(top):
        moved = sampled_moves(
            r.segments,
            scorer,
            scorer.n_positions,
            scorer.max_length,
            params.n_moves,
            params.temperature,
            seed=params.seed * 1000 + i,
        )
        out += [(f"dp_{i + 1}_move_{j + 1}", "moves", expand(m)) for j, m in enumerate(moved)]
    out += [(name, "heuristic", s) for name, s in heuristic_segmentations(frames.joints_rel_head).items()]
    return out


LabelCache = dict[tuple[Segment, ...], tuple[np.ndarray, float]]


def labelled_candidates(
    frames: FrameQuantities, model: DetectionModel, params: SegmentationParams, labelled: LabelCache | None = None
) -> list[Candidate]:
    """Every candidate with its full-model labels. A segmentation is labelled once (the moves'
    chains repeat states); `labelled` keeps the labels of one session across calls."""
    scorer = session_scorer(frames, model, params)
    labelled = {} if labelled is None else labelled
    out = []
    for name, group, segments in candidate_segmentations(frames, scorer, params):
        key = tuple(segments)
        if key not in labelled:
            labelled[key] = label_candidate(frames, segments, model, params.feature_stride)
        out.append(Candidate(name, group, key, *labelled[key]))
    return out


def vote_groups(candidates: list[Candidate], votes: VoteWeights) -> dict[str, tuple[list[Candidate], list[float]]]:
    """The members of each voted result ('dp_moves', 'heuristic', 'combined') and their votes
    (VoteWeights), the DP's best (candidates[0]) first."""
    dp_group = [c for c in candidates if c.group in ("dp", "moves")]
    heuristics = [c for c in candidates if c.group == "heuristic"]
    best = candidates[0]
    dp_votes = [votes.dp_best if c is best else 1.0 for c in dp_group]
    share = votes.heuristic_share * sum(dp_votes) / max(len(heuristics), 1)
    return {
        "dp_moves": (dp_group, dp_votes),
        "heuristic": (heuristics, [1.0] * len(heuristics)),
        "combined": (
            list(candidates),
            [votes.dp_best if c is best else share if c.group == "heuristic" else 1.0 for c in candidates],
        ),
    }


def combine(
    candidates: list[Candidate], frames: FrameQuantities, votes: VoteWeights = VoteWeights()
) -> dict[str, SegmentedSession]:
    """The four results of Table 1 rows 6-9 from the labelled candidates (DP's best first)."""
    best = candidates[0]
    results = {"dp": SegmentedSession(to_frame_numbers(best.segments, frames), best.labels)}
    for name, (members, weights) in vote_groups(candidates, votes).items():
        _, segments, labels = vote_labelings([(c.segments, c.labels) for c in members], frames.n_frames, weights)
        results[name] = SegmentedSession(to_frame_numbers(segments, frames), labels)
    return results


def dp_best(
    frames: FrameQuantities, scorer: AdditiveScorer, model: DetectionModel, feature_stride: int
) -> SegmentedSession:
    """The DP's best segmentation under `scorer` with its full-model labels."""
    (best,) = top_k_segmentations(scorer.n_positions, scorer, max_length=scorer.max_length, top_k=1)
    segments = expand_sampled_segments(best.segments, scorer.sampled_frames, frames.n_frames)
    labels, _ = label_candidate(frames, segments, model, feature_stride)
    return SegmentedSession(to_frame_numbers(segments, frames), labels)


def sub_activity_f1(results: Sequence[SegmentedSession], truths: Sequence[Labeling]) -> float:
    """Frame-level sub-activity macro F1 of results against their ground truths (the frames
    both cover), as evaluate_segmentation measures it."""
    predicted, true = [], []
    for result, truth in zip(results, truths):
        truth_segments, truth_labels = labeling_arrays(truth)
        n = max(result.segments[-1][1], truth_segments[-1][1])
        p = labels_from_segments(result.segments, result.labels[:, 0], n)
        t = labels_from_segments(truth_segments, truth_labels[:, 0], n)
        keep = (t >= 0) & (p >= 0)
        predicted.append(p[keep])
        true.append(t[keep])
    return classification_scores(np.concatenate(true), np.concatenate(predicted), len(SUB_ACTIVITIES)).macro_f1


def dp_label_f1(
    train: Sequence[tuple[FrameQuantities, Labeling]],
    scorers: Sequence[AdditiveScorer],
    model: DetectionModel,
    feature_stride: int,
) -> float:
    """Frame-level sub-activity macro F1 of the DP's best segmentations labelled by the full model."""
    results = [dp_best(frames, scorer, model, feature_stride) for (frames, _), scorer in zip(train, scorers)]
    return sub_activity_f1(results, [truth for _, truth in train])


def choose_scorer_terms(
    train: Sequence[tuple[FrameQuantities, Labeling]],
    boundary_train: Sequence[tuple[FrameQuantities, Labeling]],
    model: DetectionModel,
    params: SegmentationParams,
    weights: Sequence[float] = BOUNDARY_WEIGHTS,
    grid: Sequence[tuple[float, float]] = PRIOR_GRID,
) -> SegmentationParams:
    """`params` with the DP's boundary evidence and length prior learnt on training sessions
    (frames and ground truth). The boundary model is fitted on `boundary_train` (none when it is
    empty: the weight stays 0), the prior's log-normal on the segment lengths of `train`; then, of
    every boundary weight of `weights` and (weight, cost) pair of `grid` (multiples of the
    constant cost that matches the segment count of `train` under that boundary weight,
    scorer.fit_segment_cost), the combination whose DP segmentations of `train`, labelled by the
    full model, give the best frame-level sub-activity macro F1 over them (ties: the earlier).
    The two sets of sessions are kept apart so that the weight is chosen on sessions the boundary
    model did not see."""
    boundary = fit_boundary_model_on(boundary_train, params.boundary_stride) if boundary_train else None
    log_mean, log_std = log_normal_lengths(
        [s.end_frame - s.start_frame + 1 for _, truth in train for s in truth.segments]
    )
    counts = [len(truth.segments) for _, truth in train]
    best, best_f1 = replace(params, prior=LengthPrior(log_mean, log_std), boundary=None, boundary_weight=0.0), -1.0
    for boundary_weight in weights if boundary is not None else (0.0,):
        terms = replace(params, prior=None, boundary=boundary, boundary_weight=boundary_weight)
        scorers = [session_scorer(frames, model, terms) for frames, _ in train]
        anchor = fit_segment_cost(scorers, counts)
        for weight, cost in grid:
            prior = LengthPrior(log_mean, log_std, weight * abs(anchor), cost * anchor)
            f1 = dp_label_f1(train, [s.with_prior(prior) for s in scorers], model, params.feature_stride)
            if f1 > best_f1:
                best, best_f1 = replace(terms, prior=prior), f1
    return best


def choose_vote_weights(
    train: Sequence[tuple[FrameQuantities, Labeling]],
    model: DetectionModel,
    params: SegmentationParams,
    dp_best_votes: Sequence[float] = DP_BEST_VOTES,
    heuristic_shares: Sequence[float] = HEURISTIC_SHARES,
    temperatures: Sequence[float] = TEMPERATURES,
) -> SegmentationParams:
    """`params` with the moves' temperature and the vote's weights chosen on training sessions
    (frames and ground truth): the pair of a temperature of `temperatures` and the DP best's votes
    of `dp_best_votes` that gives the best frame-level sub-activity macro F1 of 'dp_moves' over
    them, then the heuristic candidates' share of `heuristic_shares` that gives the best F1 of
    'combined' (ties: the earlier). Why: how far the chains should wander
    from the DP's answers, how much the best should outweigh the second-best answer (mixed in at
    every frame where the two disagree) and how much the heuristics add are empirical matters,
    settled on the fold's training sessions. Each segmentation is labelled once per session
    across the temperatures."""
    truths = [truth for _, truth in train]
    caches: list[LabelCache] = [{} for _ in train]

    def best_of(
        labelled, options: Sequence[float], make: Callable[[float], VoteWeights], result: str
    ) -> tuple[VoteWeights, float]:
        chosen, chosen_f1 = make(options[0]), -1.0
        for value in options:
            votes = make(value)
            f1 = sub_activity_f1(
                [combine(candidates, frames, votes)[result] for candidates, frames in labelled], truths
            )
            if f1 > chosen_f1:
                chosen, chosen_f1 = votes, f1
        return chosen, chosen_f1

    best, best_f1, best_labelled = params, -1.0, []
    for temperature in temperatures:
        tried = replace(params, temperature=temperature)
        labelled = [
            (labelled_candidates(frames, model, tried, cache), frames) for (frames, _), cache in zip(train, caches)
        ]
        votes, f1 = best_of(labelled, dp_best_votes, lambda value: VoteWeights(dp_best=value), "dp_moves")
        if f1 > best_f1:
            best, best_f1, best_labelled = replace(tried, votes=votes), f1, labelled
    votes, _ = best_of(
        best_labelled, heuristic_shares, lambda value: VoteWeights(best.votes.dp_best, value), "combined"
    )
    return replace(best, votes=votes)


def segment_session(
    frames: FrameQuantities, model: DetectionModel, params: SegmentationParams
) -> dict[str, SegmentedSession]:
    """Segment and label one session without its ground truth: 'dp', 'dp_moves', 'heuristic', 'combined'."""
    return combine(labelled_candidates(frames, model, params), frames, params.votes)


def labeling_from(
    result: SegmentedSession, frames: FrameQuantities, model: DetectionModel, segmentation: str, feature_stride: int
) -> Labeling:
    """A Labeling of one result, with the high-level activity the fold's classifier gives it
    (from the result's segment features at `feature_stride`)."""
    segments = tuple(
        SegmentLabel(a, b, SUB_ACTIVITIES[int(row[0])], tuple(AFFORDANCES[int(x)] for x in row[1:]))
        for (a, b), row in zip(result.segments, result.labels)
    )
    labeling = Labeling("full", segmentation, "", frames.object_ids, segments)
    features = features_for_segments(frames, result.segments, feature_stride)
    activity = ACTIVITIES[int(model.activity.predict(session_descriptor(labeling, features))[0])]
    return Labeling("full", segmentation, activity, frames.object_ids, segments)
