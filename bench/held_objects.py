"""Benchmark of depth lifting on SIMULATED data: do held objects land on the hand that holds them?

Issue 2's criterion: an object held in the hand lies within 5 cm of the hand joint in >= 90% of
those frames. This simulates a corpus with depth images whose activities hold every object type
(cached in --corpus: a rerun with the same settings only converts again), converts each video
with the converter (stages.ingest.cad120.read_video, the Session that `convert` writes) and
compares the lifted centroids with the simulator's truth: the true hand joint of the hand that
holds the object (never the noisy skeleton of the files).

The frames counted are those where a hand holds the object, its tracked box is valid (inside
the image) and the tracker is not failing (no loss or drift episode: the box is on the object).
Per object type and overall it prints: those held frames; the share with a centroid; the share
within 5 cm among the frames with a centroid; the share within 5 cm among all of them (a missing
centroid counts as a miss). Results are simulated, never CAD-120 results.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/held_objects.py [--corpus DIR] [--subjects 1,3,4,5]
        [--activities LIST] [--videos-per-activity N] [--seed N] [--per-video]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from schemas import messages as m  # noqa: E402
from schemas.vocab import JOINT_INDEX  # noqa: E402
from stages.geometry import canonical_to_openni_mm  # noqa: E402
from stages.ingest.cad120 import find_videos, read_video  # noqa: E402
from stages.ingest.simulate import MARKER_NAME, SimulatedVideo, SimulationConfig, simulate_cad120, simulate_video  # noqa: E402
from stages.ingest.simulate.cad120_writer import marker_text  # noqa: E402
from stages.session import Session  # noqa: E402

# Activities that, between them, hold every object type (cup, bowl, plate, box, milk, book,
# cloth, medcinebox, remote).
ACTIVITIES = (
    "cleaning_objects",
    "having_meal",
    "stacking_objects",
    "unstacking_objects",
    "microwaving_food",
    "taking_medicine",
    "arranging_objects",
    "picking_objects",
    "making_cereal",
)
NEAR_MM = 50.0
HANDS = (JOINT_INDEX["LEFT_HAND"], JOINT_INDEX["RIGHT_HAND"])  # held_by 0 = left, 1 = right


def ensure_corpus(root: Path, config: SimulationConfig) -> None:
    """Simulate `config` into `root` unless it already holds exactly that corpus."""
    marker = root / MARKER_NAME
    if marker.is_file() and marker.read_text() == marker_text(config):
        print(f"corpus: {root} (cached)")
        return
    started = time.perf_counter()
    simulate_cad120(root, config)
    print(f"corpus: {root} (simulated in {time.perf_counter() - started:.0f} s)")


def held_distances(session: Session, truth: SimulatedVideo) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per object type: (lifted (M,) bool, distance to the holding hand (M,) mm, NaN when not
    lifted) over the counted held frames of one video."""
    centroids = canonical_to_openni_mm(session.object_centroids)
    box_valid = (session.object_flags & m.FLAG_BOX_VALID) > 0
    lifted = (session.object_flags & m.FLAG_CENTROID) > 0
    counted = (truth.held_by >= 0) & box_valid & ~truth.tracker_failed
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for k, kind in enumerate(truth.object_types):
        frames = np.flatnonzero(counted[:, k])
        if not frames.size:
            continue
        hands = truth.true_joints_mm[frames, np.take(HANDS, truth.held_by[frames, k])]
        distance = np.linalg.norm(centroids[frames, k] - hands, axis=-1)
        ok, dist = out.get(kind, (np.zeros(0, bool), np.zeros(0)))
        out[kind] = (np.concatenate([ok, lifted[frames, k]]), np.concatenate([dist, distance]))
    return out


def figures_line(name: str, lifted: np.ndarray, distance: np.ndarray) -> str:
    near = np.nan_to_num(distance, nan=np.inf) < NEAR_MM
    n, n_lifted = len(lifted), int(lifted.sum())
    among_lifted = near[lifted].mean() if n_lifted else float("nan")
    return f"{name:12s} {n:7d} {n_lifted / n:8.3f} {among_lifted:14.3f} {near.mean():12.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--corpus",
        type=Path,
        default=Path(tempfile.gettempdir()) / "atcrf-bench-held-objects",
        help="where the simulated corpus is cached (default: %(default)s)",
    )
    parser.add_argument("--subjects", default="1,3,4,5")
    parser.add_argument("--activities", default=",".join(ACTIVITIES))
    parser.add_argument("--videos-per-activity", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--per-video", action="store_true", help="also one line per video and object type")
    args = parser.parse_args()
    config = SimulationConfig(
        subjects=tuple(int(s) for s in args.subjects.split(",")),
        activities=tuple(args.activities.split(",")),
        videos_per_activity=args.videos_per_activity,
        seed=args.seed,
        depth=True,
    )
    ensure_corpus(args.corpus, config)

    truths = {}
    for subject in config.subjects:
        for activity in config.activities:
            for index in range(config.videos_per_activity):
                video = simulate_video(config, subject, activity, index)
                truths[video.video_id] = video
    by_type: dict[str, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)
    started = time.perf_counter()
    for ref in find_videos(args.corpus):
        session, _ = read_video(ref)
        for kind, (lifted, distance) in held_distances(session, truths[ref.video_id]).items():
            by_type[kind].append((lifted, distance))
            if args.per_video:
                print(figures_line(f"  {ref.video_id} {ref.activity_folder} {kind}", lifted, distance))
    print(f"converted {len(truths)} videos in {time.perf_counter() - started:.0f} s")

    print("SIMULATED data: held objects (valid box, tracker not failing) against the true hand joint")
    print(f"{'type':12s} {'frames':>7s} {'lifted':>8s} {'<5cm|lifted':>14s} {'<5cm|all':>12s}")
    everything = []
    for kind in sorted(by_type):
        lifted, distance = (np.concatenate(parts) for parts in zip(*by_type[kind]))
        everything.append((lifted, distance))
        print(figures_line(kind, lifted, distance))
    print(figures_line("all", *(np.concatenate(parts) for parts in zip(*everything))))


if __name__ == "__main__":
    main()
