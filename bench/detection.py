"""Detection benchmark (issue 4): fit time per fold, inference time per session and per segment, and
the share of OR-Tools model building against solving.

Two parts, both by default:
- real: the features step's outputs of a workspace (simulated sessions; `--features` names the step's
  cache folder, one sub-folder per session, read-only). Leave-one-subject-out: per fold, the detection
  model's fit with the fit step's parameters (bins, the full and the additive CRF, activity classifier;
  wall and CPU time), then the exact MAP labeling of every test session with both models (potentials
  included), then CP-SAT (1 worker) on the `--mip-sessions` smallest test sessions for the
  build/solve split, its energy checked against the chain's.
- synthetic (`--synthetic-sessions`; 0 skips it): CAD-120-shaped random graphs (10 segments, 1-5 objects
  in the dataset's proportions, 180/580/200/300/40/140 binary features, labels restricted by type) for
  chain speed by object count, CP-SAT against the chain by graph size, and an SSVM fit on a
  90-session label-revealing training set.
Goals: fit <= 5 min per fold on one core (both models together); inference >= 100 segments per second.

Usage: .venv/bin/python bench/detection.py [--features DIR] [--folds Subject1,...] [--mip-sessions N]
                                           [--mip-time-limit S] [--synthetic-sessions N] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

# One core per task, as in the pipeline: a multi-threaded BLAS only adds contention for these small products.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from stages.crf.energy import compute_potentials  # noqa: E402
from stages.crf.graph import allowed_from_types  # noqa: E402
from stages.crf.inference import infer  # noqa: E402
from stages.crf.learning import SsvmResult, TrainingExample, fit_ssvm  # noqa: E402
from stages.crf.synthetic import (  # noqa: E402
    CAD120_SIZES,
    label_revealing_dataset,
    random_graph,
    random_object_count,
    random_object_types,
    random_weights,
)

DEFAULT_FEATURES = REPO / "demo-workspace" / ".atcrf" / "cache" / "features"  # the workspace `make demo` leaves


class Clock:
    """Wall and CPU (process) time of a block: on a shared machine the CPU time is the one-core figure."""

    def __enter__(self) -> Clock:
        self.wall, self.cpu = -time.perf_counter(), -time.process_time()
        return self

    def __exit__(self, *exc) -> None:
        self.wall += time.perf_counter()
        self.cpu += time.process_time()


def load_sessions(folder: Path) -> dict[str, list]:
    """The labelled features step outputs under `folder`, by subject; of a session's several cache
    entries (other parameters or versions), the newest."""
    from stages.detection.store import is_labelled, load_session_features

    if not folder.is_dir():
        raise SystemExit(
            f"bench/detection.py: {folder} does not exist (run `make demo`, or give --features "
            "WORKSPACE/.atcrf/cache/features)"
        )
    newest: dict[str, tuple[str, Path]] = {}
    for session_dir in sorted(p for p in folder.iterdir() if (p / "session.json").is_file() and is_labelled(p)):
        session_id = json.loads((session_dir / "session.json").read_text())["session_id"]
        manifest = session_dir / "manifest.json"
        started = json.loads(manifest.read_text())["started_at"] if manifest.is_file() else ""
        if session_id not in newest or started > newest[session_id][0]:
            newest[session_id] = (started, session_dir)
    by_subject: dict[str, list] = {}
    for _, session_dir in sorted(newest.values(), key=lambda item: item[1]):
        subject = json.loads((session_dir / "session.json").read_text())["subject"]
        by_subject.setdefault(subject, []).append(load_session_features(session_dir))
    if not by_subject:
        raise SystemExit(f"bench/detection.py: no features step outputs (session.json) under {folder}")
    return by_subject


def describe_fit(name: str, result: SsvmResult) -> str:
    return (
        f"{name} {result.seconds:6.1f} s ({result.iterations} iterations, "
        f"{'converged' if result.converged else 'NOT converged'}, "
        f"oracle {result.oracle_seconds:.1f} s, QP {result.qp_seconds:.1f} s)"
    )


def bench_real_fold(by_subject: dict[str, list], fold: str, mip_sessions: int, mip_time_limit_s: float) -> None:
    from pipeline.steps.fit import STEP as FIT_STEP
    from stages.crf.inference import predict
    from stages.detection.examples import session_graph
    from stages.detection.model import fit_detection_model

    train = [s for subject, sessions in by_subject.items() if subject != fold for s in sessions]
    test = by_subject[fold]
    params = FIT_STEP.params
    with Clock() as fit_clock:
        model, results = fit_detection_model(
            train,
            C=params["C"],
            epsilon=params["epsilon"],
            loss=params["loss"],
            max_iterations=params["max_iterations"],
        )
    n_train_segments = sum(s.features.n_segments for s in train)
    print(
        f"fold {fold}: fit on {len(train)} sessions ({n_train_segments} segments): {fit_clock.wall:.1f} s wall, "
        f"{fit_clock.cpu:.1f} s CPU; " + "; ".join(describe_fit(name, r) for name, r in results.items())
    )
    n_segments = sum(s.features.n_segments for s in test)
    for name, additive in (("full", False), ("additive", True)):
        backends: set[str] = set()
        with Clock() as clock:
            for session in test:
                graph = session_graph(session.features, model.thresholds, additive)
                backends.add(predict(graph, model.weights[name], allowed_from_types(graph)).backend)
        print(
            f"  inference {name:8s}: {len(test)} sessions, {n_segments} segments: {1e3 * clock.wall / len(test):7.2f} "
            f"ms per session, {1e3 * clock.wall / n_segments:6.3f} ms per segment, {n_segments / clock.wall:7.0f} "
            f"segments/s wall ({n_segments / clock.cpu:7.0f} per CPU second); backend {'/'.join(sorted(backends))}; "
            "binning and potentials included"
        )
    smallest = sorted(test, key=lambda s: (s.features.n_segments * s.features.n_objects, s.features.session_id))[
        :mip_sessions
    ]
    for session in smallest:
        graph = session_graph(session.features, model.thresholds, False)
        potentials, allowed = compute_potentials(graph, model.weights["full"]), allowed_from_types(graph)
        report_mip_against_chain(
            f"  CP-SAT full, session {session.features.session_id}",
            graph.n_segments,
            graph.n_objects,
            potentials,
            allowed,
            mip_time_limit_s,
        )


def report_mip_against_chain(
    label: str, n_segments: int, n_objects: int, potentials, allowed, time_limit_s: float
) -> None:
    chain = infer(potentials, allowed, backend="chain")
    mip = infer(potentials, allowed, backend="mip", mip_time_limit_s=time_limit_s)
    share = mip.model_build_seconds / (mip.model_build_seconds + mip.solve_seconds)
    agreement = "equal" if abs(mip.energy - chain.energy) < 1e-3 else "DIFFER"
    print(
        f"{label} ({n_segments} segments x {n_objects} objects): build {mip.model_build_seconds:6.3f} s, solve "
        f"{mip.solve_seconds:7.3f} s (building {100 * share:4.1f} %), {n_segments / mip.seconds:7.2f} segments/s; "
        f"chain {1e3 * chain.seconds:6.2f} ms; energies {agreement}{'' if mip.optimal else ' (MIP hit the time limit)'}"
    )


def bench_synthetic_chain(rng: np.random.Generator, n_sessions: int) -> None:
    weights = random_weights(rng, CAD120_SIZES, scale=0.05)
    by_objects: dict[int, list[float]] = {}
    total_seconds, total_segments = 0.0, 0
    for _ in range(n_sessions):
        n_objects = random_object_count(rng)
        graph = random_graph(rng, 10, random_object_types(rng, n_objects))
        started = time.perf_counter()
        result = infer(compute_potentials(graph, weights), allowed_from_types(graph), backend="chain")
        seconds = time.perf_counter() - started  # potentials + inference: what a session costs
        by_objects.setdefault(n_objects, []).append(seconds)
        total_seconds += seconds
        total_segments += graph.n_segments
        assert result.backend == "chain"
    print(f"synthetic chain inference, {n_sessions} CAD-120-shaped sessions of 10 segments (potentials included):")
    print(
        f"  {total_segments / total_seconds:,.0f} segments/s overall, "
        f"{1e3 * total_seconds / n_sessions:.2f} ms per session mean"
    )
    for n_objects in sorted(by_objects):
        times = np.array(by_objects[n_objects])
        print(
            f"  {n_objects} object(s): {len(times):3d} sessions, {1e3 * times.mean():7.2f} ms per session "
            f"(max {1e3 * times.max():7.2f}), {1e3 * times.mean() / 10:6.3f} ms per segment"
        )


def bench_synthetic_mip(rng: np.random.Generator, shapes: list[tuple[int, int]], time_limit_s: float) -> None:
    weights = random_weights(rng, CAD120_SIZES, scale=0.05)
    print(f"synthetic CP-SAT (1 worker, time limit {time_limit_s:g} s) against the chain on the same graphs:")
    for n_segments, n_objects in shapes:
        graph = random_graph(rng, n_segments, random_object_types(rng, n_objects))
        potentials, allowed = compute_potentials(graph, weights), allowed_from_types(graph)
        report_mip_against_chain(" ", n_segments, n_objects, potentials, allowed, time_limit_s)


def bench_synthetic_fit(rng: np.random.Generator, n_sessions: int, loss: str) -> None:
    sessions = label_revealing_dataset(rng, n_sessions, 10, noise=0.2)
    examples = [TrainingExample(g, y, a) for g, y, a in sessions]
    with Clock() as clock:
        result = fit_ssvm(examples, C=0.1, epsilon=0.01, loss=loss)
    print(
        f"synthetic SSVM fit (one model), {n_sessions} sessions x 10 segments x 1-5 objects, C 0.1, epsilon 0.01, loss "
        f"{loss}: {describe_fit('', result).strip()}, {clock.cpu:.1f} s CPU, final primal "
        f"{result.primal_history[-1]:.5f}, dual {result.dual_history[-1]:.5f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--features",
        type=Path,
        default=DEFAULT_FEATURES,
        help="the features step's cache folder (one folder per session)",
    )
    parser.add_argument("--folds", default="", help="held-out subjects, comma-separated (default: every subject)")
    parser.add_argument(
        "--mip-sessions", type=int, default=2, help="test sessions per fold solved by CP-SAT too (the smallest)"
    )
    parser.add_argument("--mip-time-limit", type=float, default=60.0, help="CP-SAT time limit per graph, seconds")
    parser.add_argument(
        "--synthetic-sessions",
        type=int,
        default=90,
        help="training sessions of the synthetic fit (0: no synthetic part)",
    )
    parser.add_argument("--quick", action="store_true", help="one fold, smaller synthetic part")
    args = parser.parse_args()

    by_subject = load_sessions(args.features)
    folds = args.folds.split(",") if args.folds else sorted(by_subject)
    unknown = [f for f in folds if f not in by_subject]
    if unknown:
        raise SystemExit(
            f"bench/detection.py: no sessions of {unknown} under {args.features} (subjects: {sorted(by_subject)})"
        )
    print(
        f"real features: {args.features}, {sum(map(len, by_subject.values()))} sessions of subjects "
        f"{sorted(by_subject)}"
    )
    for fold in folds[:1] if args.quick else folds:
        bench_real_fold(by_subject, fold, args.mip_sessions, args.mip_time_limit)

    if args.synthetic_sessions:
        rng = np.random.default_rng(0)
        bench_synthetic_chain(rng, 50 if args.quick else 200)
        shapes = [(5, 1), (5, 2)] if args.quick else [(5, 1), (5, 2), (10, 1), (10, 2), (10, 3)]
        bench_synthetic_mip(rng, shapes, args.mip_time_limit)
        bench_synthetic_fit(rng, 30 if args.quick else args.synthetic_sessions, "hamming")
        if not args.quick:
            bench_synthetic_fit(rng, args.synthetic_sessions, "segment_normalised")


if __name__ == "__main__":
    main()
