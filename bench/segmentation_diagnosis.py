"""Where the points of Table 1 rows 6-9 go: a diagnosis of segmentation without ground truth.

On a workspace whose `segment` step has run (its fold models, session MCAPs and segment
predictions, found through the workspace's store as `atcrf run` left them), per fold:

1. Labels (full model) on the ground-truth segmentation, and on it with every boundary moved
   1, 3 and 7 frames later and earlier: how much a small boundary error costs the labels.
2. The DP's best under the fold's scorer (the segment step's length prior, boundary evidence and
   weight, from its manifest; the boundary model refitted on the same sessions), and the DP given
   the true number of segments (stages.segmentation.dp.best_with_segment_count), with the run's
   scorer and with the additive node and transition scores alone: boundary F1 and labels.
3. The DP's own score of the true segmentation (its best labelling; boundaries at the scorer's
   nearest positions, a true segment longer than the DP's maximum cut in equal pieces) against
   the DP's best, against the best with the true count, and against
   the truth with every boundary 7 frames off: whether the scorer prefers the truth at all.
4. Per-sub-activity boundary recall: a true boundary (named by the sub-activity that starts
   there) is found when a predicted one lies within the boundary metric's tolerance (5 frames;
   not one to one), for the run's four results and the DP with the true count.

Sub-activity micro P/R is frame-level as evaluate_segmentation computes it; means and standard
errors are over the folds; boundary F1 pools a fold's sessions. Usage:

    PYTHONPATH=. .venv/bin/python bench/segmentation_diagnosis.py --workspace WS [--jobs 2] [--json]

Prints the tables, then one JSON object as its last line (only the JSON with --json). Read-only
on the workspace.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO)]

import numpy as np  # noqa: E402

from schemas.files import SESSION_MCAP  # noqa: E402
from schemas.vocab import SUB_ACTIVITIES  # noqa: E402
from stages.evaluation.metrics import (  # noqa: E402
    BOUNDARY_TOLERANCE_FRAMES,
    BoundaryScores,
    boundary_scores,
    classification_scores,
    mean_and_stderr,
)
from stages.segmentation.candidates import (  # noqa: E402
    SegmentationParams,
    VoteWeights,
    label_candidate,
    session_scorer,
    to_frame_numbers,
)
from stages.segmentation.dp import (  # noqa: E402
    best_with_segment_count,
    fixed_scores,
    forward_messages,
    segment_node_rows,
    top_k_segmentations,
)
from stages.segmentation.heuristic import cap_segment_length  # noqa: E402
from stages.segmentation.scorer import AdditiveScorer, LengthPrior  # noqa: E402
from stages.segments import (  # noqa: E402
    Segment,
    boundaries_of,
    expand_sampled_segments,
    labels_from_segments,
    segments_from_starts,
)

SHIFTS = (1, 3, 7)  # frames every ground-truth boundary is moved by
SCORE_SHIFT = 7  # frames: the truth moved by this much is the scorer's reference of a wrong placement


@dataclass(frozen=True)
class FoldJob:
    """What one fold's diagnosis reads, located through the workspace's store."""

    fold: str
    model: Path
    segment_params: dict[str, Any]
    facts: dict[str, Any]
    predictions: Path
    test_mcaps: tuple[Path, ...]
    train_mcaps: tuple[Path, ...]
    train_features: dict[str, Path]


def fold_jobs(root: Path) -> list[FoldJob]:
    """One job per fold whose fit and segment steps have current outputs (the others are left
    out with a note on stderr)."""
    from pipeline import workflow, workspace
    from pipeline.steps.segment import PREDICTIONS_FILE

    ws = workspace.load(root)
    graph = workflow.build_graph(ws, until="segment")
    entries = workflow.current_entries(ws, graph)
    jobs = []
    for instance in graph.of_step("segment"):
        fold = instance.fold
        segment, fit = entries.get(instance.id), entries.get(("fit", instance.target))
        if fold is None or segment is None or fit is None:
            print(f"{root}: fold {instance.target} has no current fit/segment output, left out", file=sys.stderr)
            continue
        jobs.append(
            FoldJob(
                instance.target,
                fit.path,
                dict(instance.params),
                dict(segment.manifest["facts"]),
                segment.path / PREDICTIONS_FILE,
                tuple(entries[("convert", s)].path / SESSION_MCAP for s in sorted(fold.test)),
                tuple(entries[("convert", s)].path / SESSION_MCAP for s in sorted(fold.train)),
                {s: entries[("features", s)].path for s in fold.train if ("features", s) in entries},
            )
        )
    return jobs


def run_params(job: FoldJob) -> SegmentationParams:
    """The segment step's scorer and vote as its manifest records them; the boundary model refitted
    on the sessions the step fitted it on (stages.segmentation.training, deterministic)."""
    from stages.segmentation.boundary import fit_boundary_model_on
    from stages.segmentation.training import evenly_spaced, labelled_sessions, training_feature_stride

    p, f = job.segment_params, job.facts
    boundary = None
    if f.get("boundary_weight", 0.0) > 0:
        chosen = evenly_spaced(list(job.train_mcaps), p["prior_sessions"])
        others = evenly_spaced([m for m in job.train_mcaps if m not in chosen], p["boundary_sessions"])
        boundary = fit_boundary_model_on(labelled_sessions(others, p["rate_hz"]), p["boundary_stride"])
    prior = LengthPrior(f["prior_log_mean"], f["prior_log_std"], f["prior_weight"], f["prior_cost"])
    return SegmentationParams(
        boundary_stride=p["boundary_stride"],
        top_k=p["top_k"],
        n_moves=p["n_moves"],
        temperature=f["temperature"],
        prior=prior,
        boundary=boundary,
        boundary_weight=f.get("boundary_weight", 0.0),
        votes=VoteWeights(f["dp_best_votes"], f["heuristic_share"]),
        feature_stride=training_feature_stride(job.train_features),
        seed=p["seed"],
    )


def covering_starts(true_starts: Sequence[int], n: int) -> np.ndarray:
    """1-based starts (positions 1..n) of the truth's segments, frames before its first segment
    as a segment of their own."""
    return np.unique(np.concatenate([[1], np.clip(np.asarray(true_starts, dtype=np.int64), 1, n)]))


def shifted(starts: np.ndarray, n: int, by: int) -> list[Segment]:
    """The segmentation with every boundary `by` frames later (earlier when negative), kept at
    least one frame apart and inside 2..n."""
    moved = np.clip(starts[1:] + by, 2, n)
    return segments_from_starts(np.unique(np.concatenate([[1], moved])), n)


def positions_of(starts: np.ndarray, scorer: AdditiveScorer) -> np.ndarray:
    """1-based scorer positions of frame starts: the nearest position (as the boundary model's
    labels), a segment longer than the scorer's maximum cut into equal pieces (the DP could not
    represent it otherwise)."""
    stride = scorer.boundary_stride
    at = np.clip(np.rint((starts - 1) / stride).astype(np.int64), 0, scorer.n_positions - 1) + 1
    return cap_segment_length(np.unique(np.concatenate([[1], at])), scorer.n_positions, scorer.max_length)


def best_labelling_score(position_starts: np.ndarray, scorer: AdditiveScorer) -> float:
    """The DP score of a segmentation (positions) under its best labelling."""
    transition, start = fixed_scores(scorer)
    nodes = segment_node_rows(position_starts, scorer.n_positions, scorer)
    return float(forward_messages(nodes, transition, start)[-1].max())


def boundary_hits(predicted: Sequence[Segment], true: Sequence[Segment]) -> np.ndarray:
    """(len(true) - 1,) bool: a predicted boundary within the tolerance of each true one."""
    pred = boundaries_of(predicted)
    truth = boundaries_of(true)
    if len(pred) == 0:
        return np.zeros(len(truth), dtype=bool)
    return np.abs(truth[:, None] - pred[None, :]).min(axis=1) <= BOUNDARY_TOLERANCE_FRAMES


class Tally:
    """Frame labels and boundary counts of one variant over a fold's sessions."""

    def __init__(self) -> None:
        self.truth: list[np.ndarray] = []
        self.predicted: list[np.ndarray] = []
        self.boundaries = BoundaryScores(0, 0, 0)
        self.segments: list[float] = []

    def add(self, segments: Sequence[Segment], labels: np.ndarray, truth) -> None:
        n = max(segments[-1][1], truth.segments[-1][1])
        predicted = labels_from_segments(segments, labels[:, 0], n)
        true = truth.per_frame(n)[:, 0]
        keep = true >= 0
        self.truth.append(true[keep])
        self.predicted.append(predicted[keep])
        self.boundaries = self.boundaries + boundary_scores(segments, truth.segments)
        self.segments.append(len(segments) / len(truth.segments))

    def summary(self) -> dict[str, float]:
        if not self.truth:
            return {}
        scores = classification_scores(np.concatenate(self.truth), np.concatenate(self.predicted), len(SUB_ACTIVITIES))
        return {
            "sub_micro": scores.micro_pr,
            "sub_macro_f1": scores.macro_f1,
            "boundary_f1": self.boundaries.f1,
            "boundary_recall": self.boundaries.recall,
            "segments_ratio": float(np.mean(self.segments)),
        }


def run_predictions(path: Path) -> dict[str, dict[str, tuple[list[Segment], np.ndarray]]]:
    """{session id: {segmentation: (segments, (S, 1) sub-activity indices)}} of the segment step's predictions."""
    import pyarrow.parquet as pq

    from schemas.vocab import SUB_ACTIVITY_INDEX

    columns = ["session_id", "segmentation", "target", "segment", "start_frame", "end_frame", "predicted"]
    out: dict[str, dict[str, dict[int, tuple[Segment, int]]]] = {}
    for r in pq.read_table(path, columns=columns).to_pylist():
        if r["target"] == "sub_activity":
            out.setdefault(r["session_id"], {}).setdefault(r["segmentation"], {})[r["segment"]] = (
                (r["start_frame"], r["end_frame"]),
                SUB_ACTIVITY_INDEX[r["predicted"]],
            )
    return {
        session: {
            name: ([v[i][0] for i in sorted(v)], np.array([[v[i][1]] for i in sorted(v)], dtype=np.int64))
            for name, v in by.items()
        }
        for session, by in out.items()
    }


def diagnose_fold(job: FoldJob) -> dict[str, Any]:
    from stages.detection.model import DetectionModel
    from stages.detection.store import has_ground_truth
    from stages.features.frame import frame_quantities
    from stages.resample import resample_session
    from stages.segmentation.results import truth_of
    from stages.session_mcap import read_session_mcap

    model = DetectionModel.load(job.model)
    params = run_params(job)
    additive_only = SegmentationParams(boundary_stride=params.boundary_stride, feature_stride=params.feature_stride)
    predictions = run_predictions(job.predictions)
    tallies: dict[str, Tally] = {}
    recall: dict[str, dict[str, list[int]]] = {}  # variant -> sub-activity -> [found, total]
    gaps: dict[str, list[float]] = {"best": [], "best_true_count": [], "shifted": [], "additive_shifted": []}

    def tally(name: str) -> Tally:
        return tallies.setdefault(name, Tally())

    def record_recall(name: str, predicted: Sequence[Segment], truth, true_labels: np.ndarray) -> None:
        hits = boundary_hits(predicted, truth.segments)
        for hit, label in zip(hits, true_labels[1:]):
            cell = recall.setdefault(name, {}).setdefault(SUB_ACTIVITIES[int(label)], [0, 0])
            cell[0] += int(hit)
            cell[1] += 1

    for path in job.test_mcaps:
        session = resample_session(read_session_mcap(path), job.segment_params["rate_hz"])
        if not has_ground_truth(session):
            continue
        frames = frame_quantities(session)
        truth = truth_of(session.ground_truth, "")
        n = frames.n_frames
        position = {int(f): i + 1 for i, f in enumerate(frames.frame_numbers)}
        true_starts = covering_starts([position[a] for a, _ in truth.segments if a in position], n)
        true_segments = segments_from_starts(true_starts, n)
        variants: dict[str, list[Segment]] = {"ground truth": true_segments}
        for d in SHIFTS:
            variants[f"truth +{d} frames"] = shifted(true_starts, n, d)
            variants[f"truth -{d} frames"] = shifted(true_starts, n, -d)
        scorers = {
            "": session_scorer(frames, model, params),
            " (additive only)": session_scorer(frames, model, additive_only),
        }
        for suffix, scorer in scorers.items():
            (best,) = top_k_segmentations(scorer.n_positions, scorer, max_length=scorer.max_length, top_k=1)
            truth_positions = positions_of(true_starts, scorer)
            counted = best_with_segment_count(scorer.n_positions, scorer, len(truth_positions), scorer.max_length)
            variants["dp" + suffix] = expand_sampled_segments(best.segments, scorer.sampled_frames, n)
            if counted is not None:
                variants["dp, true count" + suffix] = expand_sampled_segments(
                    counted.segments, scorer.sampled_frames, n
                )
            truth_score = best_labelling_score(truth_positions, scorer)
            off = np.mean(
                [
                    best_labelling_score(positions_of(s, scorer), scorer)
                    for s in (true_starts[1:] + SCORE_SHIFT, true_starts[1:] - SCORE_SHIFT)
                ]
                if len(true_starts) > 1
                else [truth_score]
            )
            per_boundary = max(len(truth_positions) - 1, 1)
            if suffix:
                gaps["additive_shifted"].append((truth_score - off) / per_boundary)
            else:
                gaps["best"].append((best.score - truth_score) / per_boundary)
                if counted is not None:
                    gaps["best_true_count"].append((counted.score - truth_score) / per_boundary)
                gaps["shifted"].append((truth_score - off) / per_boundary)
        for name, segments in variants.items():
            labels, _ = label_candidate(frames, segments, model, params.feature_stride)
            framed = list(to_frame_numbers(segments, frames))
            tally(name).add(framed, labels, truth)
            if name.startswith("dp, true count"):
                record_recall(name, framed, truth, truth.labels[:, 0])
        for name, (segments, labels) in predictions.get(session.info.session_id, {}).items():
            tally(f"run: {name}").add(segments, labels, truth)
            record_recall(f"run: {name}", segments, truth, truth.labels[:, 0])
    return {
        "fold": job.fold,
        "variants": {name: t.summary() for name, t in tallies.items()},
        "recall": recall,
        "score_gaps": {k: float(np.mean(v)) if v else float("nan") for k, v in gaps.items()},
        "params": {
            "boundary_weight": params.boundary_weight,
            "prior_weight": params.prior.weight if params.prior else 0.0,
            "prior_cost": params.prior.cost if params.prior else 0.0,
        },
    }


def summarise(folds: list[dict[str, Any]]) -> dict[str, Any]:
    """Means and standard errors over folds; per-sub-activity recall pooled over folds."""
    variants: dict[str, dict[str, list[float]]] = {}
    for fold in folds:
        for name, summary in fold["variants"].items():
            for metric, value in summary.items():
                variants.setdefault(name, {}).setdefault(metric, []).append(value)
    table = {
        name: {metric: mean_and_stderr(values) for metric, values in metrics.items()}
        for name, metrics in variants.items()
    }
    recall: dict[str, dict[str, list[int]]] = {}
    for fold in folds:
        for name, by_label in fold["recall"].items():
            for label, (found, total) in by_label.items():
                cell = recall.setdefault(name, {}).setdefault(label, [0, 0])
                cell[0] += found
                cell[1] += total
    gaps = {k: mean_and_stderr([f["score_gaps"][k] for f in folds]) for k in folds[0]["score_gaps"]}
    return {"table": table, "recall": recall, "score_gaps": gaps}


def print_tables(summary: dict[str, Any]) -> None:
    def cell(pair) -> str:
        mean, se = pair
        return f"{100 * mean:.1f} ± {100 * se:.1f}"

    print("| variant | sub-activity micro P/R | sub-activity macro F1 | boundary F1 | segments ratio |")
    print("|---|---|---|---|---|")
    for name, metrics in summary["table"].items():
        row = [cell(metrics[m]) if m in metrics else "—" for m in ("sub_micro", "sub_macro_f1", "boundary_f1")]
        ratio = f"{metrics['segments_ratio'][0]:.2f}" if "segments_ratio" in metrics else "—"
        print(f"| {name} | {' | '.join(row)} | {ratio} |")
    print()
    names = list(summary["recall"])
    print("| true boundary into | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for label in SUB_ACTIVITIES:
        cells = []
        for name in names:
            found, total = summary["recall"][name].get(label, [0, 0])
            cells.append(f"{found / total:.2f} ({total})" if total else "—")
        print(f"| {label} | " + " | ".join(cells) + " |")
    print()
    for key, (mean, se) in summary["score_gaps"].items():
        print(f"score gap per true boundary, {key}: {mean:.3f} ± {se:.3f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workspace", type=Path, required=True)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--folds", help="comma-separated fold names (default: every fold)")
    parser.add_argument("--max-sessions", type=int, help="test sessions per fold (default: all), for a quick look")
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    args = parser.parse_args()
    jobs = [
        replace(job, test_mcaps=job.test_mcaps[: args.max_sessions])
        for job in fold_jobs(args.workspace)
        if not args.folds or job.fold in args.folds.split(",")
    ]
    if not jobs:
        raise SystemExit(f"{args.workspace}: no fold with current fit and segment outputs: run `atcrf run` first")
    with ProcessPoolExecutor(args.jobs) as pool:
        folds = list(pool.map(diagnose_fold, jobs))
    summary = summarise(folds)
    if not args.json:
        print_tables(summary)
    print(json.dumps({"workspace": str(args.workspace), "folds": folds, **summary}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
