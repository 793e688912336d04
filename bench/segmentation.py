"""Segmentation without ground truth: DP time, and one session's whole segment-and-label pass.

Session: the synthetic one of the features tests (tests/features_synthetic.py) with noise,
1300 frames (CAD-120's longest video), 3 objects. Weights are random (no trained model is
needed for timing); bin thresholds are fitted on the session's own 25 uniform segments (the full feature set,
which includes every additive-model column).

Figures (one core, best of REPEATS):
1. The DP alone (stages.segmentation.dp) on a precomputed node table of 1300 positions x L x 10
   sub-activities, for L = 100, 200 (the default) and 300; top-2 distinct segmentations and
   top-2 labelled paths.
2. The additive scorer (stages.segmentation.scorer): node scores of every candidate segment
   (end, length <= L, sub-activity) from the additive-model features (stages.features.prefix),
   binned, with random additive-model weights: sub-activity node + per object the best allowed
   affordance of object node + skeleton-object edge. Then the DP on it. Twice: with a boundary allowed at every frame
   (1300 positions, L = 200) and every 5th frame (260 positions, L = 40; the boundary metric's
   tolerance is 5 frames anyway), since the scorer's cost grows with positions x L.
3. Heuristic segmentation quality on simulated videos (one per subject and activity, the
   simulator's default noise): boundary P/R/F1 (tolerance 5 frames, pooled) and mean segments
   ratio of every graph-based candidate of the default grid and of the uniform ones.
4. The per-session pass of the segment step (stages.segmentation.candidates) with boundaries
   every 5 frames, boundary evidence (weight 1) and a segment cost for ~25 DP segments: DP top-2,
   a Metropolis chain of merge/split moves from each (10 states, at the default temperature), the
   heuristic candidates, each distinct candidate labelled by the full model (features, bins,
   exact inference with random weights), the per-frame votes.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]

import numpy as np  # noqa: E402
from features_synthetic import synthetic_session  # noqa: E402

from schemas.vocab import ACTIVITIES  # noqa: E402
from stages.activity.classifier import N_FEATURES, ActivityClassifier  # noqa: E402
from stages.crf.graph import K_AFFORDANCES, K_SUB_ACTIVITIES  # noqa: E402
from stages.crf.synthetic import random_weights  # noqa: E402
from stages.detection.examples import session_graph  # noqa: E402
from stages.detection.model import DetectionModel  # noqa: E402
from stages.evaluation.metrics import BoundaryScores, boundary_scores, segments_ratio  # noqa: E402
from stages.features.binning import fit_bins  # noqa: E402
from stages.features.frame import frame_quantities  # noqa: E402
from stages.features.segment import features_for_segments  # noqa: E402
from stages.features.stride import DEFAULT_STRIDE  # noqa: E402
from stages.segmentation.boundary import fit_boundary_model_on  # noqa: E402
from stages.segmentation.candidates import (  # noqa: E402
    Candidate,
    LabelCache,
    SegmentationParams,
    candidate_segmentations,
    combine,
    label_candidate,
    session_scorer,
)
from stages.segmentation.dp import DEFAULT_MAX_SEGMENT_FRAMES, table_scorer, top_k_segmentations  # noqa: E402
from stages.segmentation.heuristic import heuristic_segmentations  # noqa: E402
from stages.segmentation.scorer import DEFAULT_BOUNDARY_STRIDE, LengthPrior, fit_segment_cost  # noqa: E402

REPEATS = 3
N_FRAMES = 1300
OBJECTS = ((2, 0.5, 0.8), (2.5, -0.5, 0.9), (1.8, 0.0, 0.85))
TARGET_SEGMENTS = 25  # 1300 frames / CAD-120's mean segment of ~52 frames


def best(fn, repeats: int = REPEATS) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return min(times)


def bench_dp_alone() -> None:
    rng = np.random.default_rng(0)
    transition = rng.normal(size=(K_SUB_ACTIVITIES, K_SUB_ACTIVITIES))
    for max_length in (100, DEFAULT_MAX_SEGMENT_FRAMES, 300):
        table = rng.normal(size=(N_FRAMES, max_length, K_SUB_ACTIVITIES))
        scorer = table_scorer(table, transition)
        for distinct in (True, False):
            t = best(lambda: top_k_segmentations(N_FRAMES, scorer, max_length=max_length, top_k=2, distinct=distinct))
            kind = "distinct segmentations" if distinct else "labelled paths"
            print(f"  DP alone, {N_FRAMES} positions, L = {max_length}, top-2 {kind}: {t * 1e3:.1f} ms")


def random_model(full, thresholds, seed: int) -> DetectionModel:
    """A detection model with random weights (timing needs no training)."""
    rng = np.random.default_rng(seed)
    weights = {
        name: random_weights(rng, session_graph(full, thresholds, additive).sizes, scale=0.1)
        for name, additive in (("full", False), ("additive", True))
    }
    return DetectionModel(
        thresholds=thresholds,
        weights=weights,
        activity=ActivityClassifier(rng.normal(size=(len(ACTIVITIES), N_FEATURES + 1))),
        sub_activity_frequency=np.ones(K_SUB_ACTIVITIES),
        affordance_frequency=np.ones(K_AFFORDANCES),
        activity_frequency=np.ones(len(ACTIVITIES)),
        training_sessions=(),
    )


def bench_heuristics_on_simulated() -> None:
    from schemas.feature_tables import FEATURE_JOINTS
    from schemas.vocab import ACTIVITIES, JOINT_INDEX
    from stages.ingest.simulate.config import SimulationConfig
    from stages.ingest.simulate.video import simulate_video

    config = SimulationConfig(depth=False)
    joints, head = [JOINT_INDEX[j] for j in FEATURE_JOINTS], JOINT_INDEX["HEAD"]
    videos = []
    for subject in config.subjects:
        for activity in ACTIVITIES:
            video = simulate_video(config, subject, activity, 0)
            # Head-relative OpenNI mm: distances do not change under the canonical axes and
            # metres (edge weights are normalised by their mean anyway).
            rel_head = video.noisy_joints_mm[:, joints] - video.noisy_joints_mm[:, [head]]
            videos.append((rel_head, [(g.start_frame, g.end_frame) for g in video.segments]))
    pooled: dict[str, BoundaryScores] = {}
    ratios: dict[str, list[float]] = {}
    started = time.perf_counter()
    for rel_head, truth in videos:
        for name, segments in heuristic_segmentations(rel_head).items():
            pooled[name] = pooled.get(name, BoundaryScores(0, 0, 0)) + boundary_scores(segments, truth)
            ratios.setdefault(name, []).append(segments_ratio(segments, truth))
    seconds = time.perf_counter() - started
    print(
        f"  heuristic candidates on {len(videos)} simulated videos ({seconds / len(videos) * 1e3:.1f} ms per video for "
        f"all {len(pooled)}):"
    )
    for name, scores in pooled.items():
        print(
            f"    {name:18s} boundary P {scores.precision:.2f} R {scores.recall:.2f} F1 {scores.f1:.2f}, "
            f"segments ratio {np.mean(ratios[name]):.2f}"
        )


def main() -> None:
    print(f"segmentation bench ({N_FRAMES} frames, {K_SUB_ACTIVITIES} sub-activities, 3 objects, one core)")
    bench_dp_alone()

    bounds = np.linspace(0, N_FRAMES, 26).astype(int)
    uniform = tuple((int(a) + 1, int(b)) for a, b in zip(bounds[:-1], bounds[1:]))
    session = synthetic_session(n_frames=N_FRAMES, object_positions=OBJECTS, segments=uniform, seed=1)
    frames = frame_quantities(session)
    full = features_for_segments(frames, uniform, DEFAULT_STRIDE)
    model = random_model(full, fit_bins([full]), seed=2)  # the full feature set holds every additive column

    for stride in (1, DEFAULT_BOUNDARY_STRIDE):
        params = SegmentationParams(boundary_stride=stride)
        started = time.perf_counter()
        scorer = session_scorer(frames, model, params)
        t_table = time.perf_counter() - started
        t_dp = best(lambda: top_k_segmentations(scorer.n_positions, scorer, max_length=scorer.max_length))
        n_candidates = int(np.count_nonzero(np.isfinite(scorer.table[..., 0])))
        print(
            f"  additive scorer, boundaries every {stride} frame(s): {scorer.n_positions} positions, L = "
            f"{scorer.max_length}: node scores of {n_candidates} candidate segments {t_table:.2f} s "
            f"({t_table / n_candidates * 1e6:.1f} us per segment); DP top-2 on them {t_dp * 1e3:.1f} ms"
        )
    bench_heuristics_on_simulated()
    pass_of_one_session(frames, session.ground_truth, model)


def pass_of_one_session(frames, truth, model: DetectionModel) -> None:
    """Time the whole segment-and-label pass (stages.segmentation.candidates) of one session,
    with boundary evidence (a boundary model fitted on the session's own uniform truth: timing only)."""
    started = time.perf_counter()
    boundary = fit_boundary_model_on([(frames, truth)], DEFAULT_BOUNDARY_STRIDE)
    print(f"  boundary model fitted on one {N_FRAMES}-frame session: {(time.perf_counter() - started) * 1e3:.1f} ms")
    scorer = session_scorer(frames, model, SegmentationParams(boundary=boundary, boundary_weight=1.0))
    cost = fit_segment_cost([scorer], [TARGET_SEGMENTS])
    params = SegmentationParams(prior=LengthPrior(cost=cost), boundary=boundary, boundary_weight=1.0)
    timings: dict[str, float] = {}

    def timed(name: str, fn):
        started = time.perf_counter()
        value = fn()
        timings[name] = timings.get(name, 0.0) + time.perf_counter() - started
        return value

    started = time.perf_counter()
    scorer = timed("additive node scores and boundary log-odds", lambda: session_scorer(frames, model, params))
    named = timed("DP top-2, moves, heuristics", lambda: candidate_segmentations(frames, scorer, params))
    labels: LabelCache = {}  # as labelled_candidates does: each distinct segmentation once
    for _, _, segments in named:
        if tuple(segments) not in labels:
            labels[tuple(segments)] = timed(
                "full-model labeling", lambda s=segments: label_candidate(frames, s, model, params.feature_stride)
            )
    labelled = [Candidate(name, group, tuple(segments), *labels[tuple(segments)]) for name, group, segments in named]
    results = timed("votes", lambda: combine(labelled, frames))
    total = time.perf_counter() - started
    groups = [c.group for c in labelled]
    print(
        f"  per-session pass (DP boundaries every {params.boundary_stride} frames, segment cost {cost:.2f} for "
        f"~{TARGET_SEGMENTS} segments): {len(labelled)} candidates ({groups.count('dp')} DP + {groups.count('moves')} "
        f"moves + {groups.count('heuristic')} heuristic; {len(labels)} distinct), {sum(len(k) for k in labels)} "
        f"segments labelled, total {total:.2f} s; segments per result: "
        f"{', '.join(f'{k} {len(r.segments)}' for k, r in results.items())}"
    )
    for name, seconds in timings.items():
        print(f"    {name}: {seconds * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
