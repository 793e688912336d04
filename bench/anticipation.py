"""Anticipation speed (issue 14): anticipation points and observed frames per second, one core.

Setting: simulated sessions in memory (tests/anticipation_data.py: the simulator without depth,
objects at their true centroids), simulator seed `--seed`. The fold is trained on subjects 1, 3
and 4, one video of every activity, with a detection model of `--iterations` cutting-plane
iterations (few: enough for timing, not for accuracy) and the anticipation model fitted on the
same sessions; the test sessions are `--sessions` videos of subject 5 (the activities in turn).
The anticipation points and seeds are the online loop's (stages.anticipation.online), horizons
1, 3 and 10 s, 10 hypotheses; each method runs by that loop, 'full' re-segmenting the last
`--lookback-s` of the past at each point (default the loop's; 'none': the whole prefix).

Per segmentation ('ground_truth', 'heuristic') it times observing the past at every point
(stages.anticipation.observe: truncation, frame quantities, segment features, the CRF's labels),
the part every method shares, and per method the online loop over the sessions, observing
included. Figures:
- observe: points per second of observing alone;
- per method, "method alone": points per second of the loop's time less observing's (null where
  that is not positive: a method cheaper than the noise of the two timings; for 'full' over the
  heuristic past, which does not read the observed past, the loop does not observe it);
- per method, "points/s": points per second of observing and the method together, what
  `anticipate_session` costs for one method;
- per method, "frames/s" (observed frames per second): session frames covered per second of
  compute, i.e. the sessions' total length in frames over the time to anticipate every one of
  them at every point (observing included). At 14 Hz with a point every 0.5 s, 14 frames/s is
  keeping up with the recording.
Times are CPU seconds of this process (one thread: the BLAS and OpenMP pools are set to one
thread before numpy is imported), so that other jobs on a shared machine weigh less; wall
seconds are in the JSON too. Each measurement is repeated `--repeats` times and the best kept.
The load average before and after is printed. Then the CPU seconds of 'full' over the heuristic
past by piece (`pieces`).

Usage: .venv/bin/python bench/anticipation.py [--sessions N] [--seed S] [--iterations I]
                                               [--repeats R] [--lookback-s SECONDS|none] [--json]
Prints a table, then one JSON object as its last line (only the JSON with --json).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

for _pool in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_pool] = "1"  # one core: set before numpy is imported

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from schemas.vocab import ACTIVITIES  # noqa: E402
from stages.anticipation.methods import METHODS  # noqa: E402
from stages.anticipation.models import DEFAULT_CONTACT_M, fit_anticipation_model  # noqa: E402
from stages.anticipation.motion import fit_motion_model  # noqa: E402
from stages.anticipation.observe import SEGMENTATIONS, observe  # noqa: E402
from stages.anticipation.online import DEFAULT_LOOKBACK_S, anticipate_methods, anticipation_points  # noqa: E402
from stages.detection.model import fit_detection_model  # noqa: E402
from stages.features.frame import frame_quantities  # noqa: E402
from stages.segmentation.candidates import SegmentationParams, choose_scorer_terms, choose_vote_weights  # noqa: E402
from tests.anticipation_data import session_features, simulated_session  # noqa: E402

TRAIN_SUBJECTS = (1, 3, 4)
TEST_SUBJECT = 5
HORIZONS_S = (1.0, 3.0, 10.0)
RATE_HZ = 14.0
N_HYPOTHESES = 10
SEGMENTATION_EVERY = 5  # of the training sessions, the ones the segmentation terms are chosen on


class Clock:
    """CPU (this process) and wall seconds of a block."""

    def __enter__(self) -> Clock:
        self.cpu, self.wall = -time.process_time(), -time.perf_counter()
        return self

    def __exit__(self, *exc) -> None:
        self.cpu += time.process_time()
        self.wall += time.perf_counter()


def best_of(repeats: int, run) -> tuple[float, float, object]:
    """The smallest CPU and wall seconds of `repeats` runs of `run()`, and its last result."""
    cpu, wall, result = [], [], None
    for _ in range(repeats):
        with Clock() as clock:
            result = run()
        cpu.append(clock.cpu)
        wall.append(clock.wall)
    return min(cpu), min(wall), result


def machine() -> dict:
    model = ""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        model = next(
            (line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines() if "model name" in line), ""
        )
    return {"cpu": model, "cores": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__}


def fold(seed: int, iterations: int):
    """The detection, anticipation and motion models of the training sessions, and the
    segmentation terms 'full' segments a past with: the DP's length prior, the moves' temperature
    and the vote's weights, chosen on every SEGMENTATION_EVERY-th training session as the segment
    step chooses them (stages.segmentation.training; no boundary evidence)."""
    sessions = [simulated_session(s, a, seed=seed) for s in TRAIN_SUBJECTS for a in ACTIVITIES]
    train = [session_features(s) for s in sessions]
    detection, *_ = fit_detection_model(train, max_iterations=iterations)
    motion = fit_motion_model(sessions, DEFAULT_CONTACT_M)
    model = fit_anticipation_model(train, detection.thresholds, RATE_HZ)
    labelled = [(frame_quantities(s), s.ground_truth) for s in sessions[::SEGMENTATION_EVERY]]
    terms = choose_scorer_terms(labelled, [], detection, SegmentationParams(feature_stride=model.stride))
    return detection, model, motion, choose_vote_weights(labelled, detection, terms)


def test_sessions(n: int, seed: int) -> list:
    return [
        simulated_session(TEST_SUBJECT, ACTIVITIES[i % len(ACTIVITIES)], i // len(ACTIVITIES), seed) for i in range(n)
    ]


def anticipate_all(
    sessions: list, methods: list[str], segmentation: str, detection, model, motion, terms, seed: int, lookback_s
) -> None:
    """Every session anticipated by the online loop at the protocol's points, as the anticipate step runs it."""
    for s in sessions:
        anticipate_methods(
            s,
            detection,
            model,
            methods,
            segmentation,
            HORIZONS_S,
            0.5,
            RATE_HZ,
            seed,
            None,
            N_HYPOTHESES,
            motion,
            segmentation_params=terms,
            lookback_s=lookback_s,
        )


def pieces(sessions: list, detection, model, motion, terms, seed: int, lookback_s: float | None) -> dict:
    """CPU seconds of 'full' over the heuristic past by piece (cProfile's cumulative times of the
    online loop): the prefix's frame quantities (the rest of observing, which 'full' does not
    read), the past's online segmentation (particles.resegment), sampling
    (particles.draw_particles: chains, lengths, heatmaps, targets, curves), the energy (the
    potentials of the particles' synthetic chain and the chain energies) and the features of the
    future frames (the rest of particles.particle_energies)."""
    import cProfile
    import pstats

    profile = cProfile.Profile(time.process_time)
    profile.enable()
    anticipate_all(sessions, ["full"], "heuristic", detection, model, motion, terms, seed, lookback_s)
    profile.disable()
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    by_name = {(Path(f).stem, fn): v for (f, _, fn), v in stats.items()}
    total = sum(v[2] for v in stats.values())
    energies = by_name[("particles", "particle_energies")]
    chain = by_name[("augmented", "chain_energies")][3]
    potentials = by_name[("energy", "compute_potentials")][4]
    inside = sum(v[3] for (f, _, fn), v in potentials.items() if fn == "particle_energies")
    return {
        "points": sum(len(anticipation_points(s, 0.5, RATE_HZ)) for s in sessions),
        "cpu_s": total,
        "frame quantities": by_name[("frame", "frame_quantities")][3],
        "segmentation": by_name[("particles", "resegment")][3],
        "sampling": by_name[("particles", "draw_particles")][3],
        "energy": chain + inside,
        "features of future frames": energies[3] - chain - inside,
    }


def measure(sessions: list, detection, model, motion, terms, repeats: int, seed: int, lookback_s: float | None) -> dict:
    """Observing alone from the points' pasts; each method by the online loop
    (stages.anticipation.online.anticipate_methods, observing included, as the anticipate step
    runs it: the lookback of 'full' carries state from point to point), "method alone" being the
    loop's time less observing's."""
    points = [(s, t) for s in sessions for t in anticipation_points(s, 0.5, RATE_HZ)]
    frames = sum(s.n_frames for s in sessions)
    out: dict = {"points": len(points), "frames": frames, "observe": {}, "methods": {m: {} for m in METHODS}}
    for segmentation in SEGMENTATIONS:
        cpu, wall, _ = best_of(
            repeats, lambda: [observe(s, t, segmentation, detection, model.stride, model.contact_m) for s, t in points]
        )
        out["observe"][segmentation] = {"cpu_s": cpu, "wall_s": wall, "points_per_s": len(points) / cpu}
        for method in METHODS:
            m_cpu, m_wall, _ = best_of(
                repeats,
                lambda: anticipate_all(
                    sessions, [method], segmentation, detection, model, motion, terms, seed, lookback_s
                ),
            )
            out["methods"][method][segmentation] = {
                "cpu_s": m_cpu,
                "wall_s": m_wall,
                "method_points_per_s": len(points) / (m_cpu - cpu) if m_cpu > cpu else None,
                "points_per_s": len(points) / m_cpu,
                "frames_per_s": frames / m_cpu,
            }
    return out


def alone(points_per_s: float | None) -> str:
    return f"{'-':>16s}" if points_per_s is None else f"{points_per_s:16.1f}"


def table(result: dict) -> str:
    rows = [
        f"{result['sessions']} simulated test sessions (seed {result['seed']}), {result['points']} points, "
        f"{result['frames']} frames; detection model of {result['iterations']} SSVM iterations; one thread, CPU "
        f"seconds, best of {result['repeats']}; 'full' lookback {result['lookback_s']} s; load average before "
        f"{result['load_before']}, after "
        f"{result['load_after']}",
        f"{'':16s}" + "".join(f"{seg:>44s}" for seg in SEGMENTATIONS),
        f"{'':16s}" + f"{'method alone':>16s}{'points/s':>14s}{'frames/s':>14s}" * len(SEGMENTATIONS),
    ]
    observe_row = "".join(f"{result['observe'][seg]['points_per_s']:16.1f}{'':>28s}" for seg in SEGMENTATIONS)
    rows.append(f"{'observe':16s}{observe_row}")
    for method in METHODS:
        cells = "".join(
            f"{alone(r['method_points_per_s'])}{r['points_per_s']:14.1f}{r['frames_per_s']:14.1f}"
            for r in (result["methods"][method][seg] for seg in SEGMENTATIONS)
        )
        rows.append(f"{method:16s}{cells}")
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=4, help="simulated test sessions (subject 5)")
    parser.add_argument("--seed", type=int, default=3, help="simulator seed (and the anticipation seed)")
    parser.add_argument("--iterations", type=int, default=15, help="SSVM iterations of the detection model")
    parser.add_argument("--repeats", type=int, default=2, help="runs of each measurement, the best kept")
    parser.add_argument(
        "--lookback-s",
        default=str(DEFAULT_LOOKBACK_S),
        help="seconds of the past 'full' re-segments at each point, or 'none' for the whole prefix",
    )
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    args = parser.parse_args()
    if args.sessions < 1 or args.repeats < 1 or args.iterations < 1:
        parser.error("--sessions, --repeats and --iterations must be at least 1")
    try:
        lookback_s = None if args.lookback_s.lower() == "none" else float(args.lookback_s)
    except ValueError:
        parser.error(f"--lookback-s must be a number of seconds or 'none', got {args.lookback_s!r}")
    load_before = [round(x, 2) for x in os.getloadavg()]
    detection, model, motion, terms = fold(args.seed, args.iterations)
    sessions = test_sessions(args.sessions, args.seed)
    measured = measure(sessions, detection, model, motion, terms, args.repeats, args.seed, lookback_s)
    measured["full_pieces_cpu_s"] = pieces(sessions, detection, model, motion, terms, args.seed, lookback_s)
    result = {
        "sessions": args.sessions,
        "seed": args.seed,
        "iterations": args.iterations,
        "repeats": args.repeats,
        "lookback_s": lookback_s,
        "horizons_s": list(HORIZONS_S),
        "machine": machine(),
        "load_before": load_before,
        "load_after": [round(x, 2) for x in os.getloadavg()],
        **measured,
    }
    if not args.json:
        print(table(result))
        print("full (heuristic past), CPU s by piece:", json.dumps(result["full_pieces_cpu_s"]))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
