"""Pipeline benchmark: the first run per stage and a no-op re-run over the simulated corpus.

    .venv/bin/python bench/pipeline.py [--dir DIR] [--subjects LIST] [--activities LIST]
                                       [--videos-per-activity N] [--jobs N] [--depth]

Builds a workspace over a simulated corpus of 126 sessions by default (7 subjects x 6
activities x 3 videos; without depth images unless --depth, which costs about 20 core-seconds
per video in simulation and conversion), runs it
once with the process executor, then re-runs it with nothing changed: in process, and as the
`atcrf run` command (including interpreter start-up). Goal: the no-op re-run within 3 s.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main() -> int:
    from pipeline import workflow, workspace
    from pipeline.sources import simulation_source

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", type=Path, help="workspace folder (default: a temporary one)")
    parser.add_argument("--subjects", default="1,3,4,5,6,7,8")
    parser.add_argument(
        "--activities",
        default="arranging_objects,cleaning_objects,having_meal,making_cereal,microwaving_food,picking_objects",
    )
    parser.add_argument("--videos-per-activity", type=int, default=3)
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--depth", action="store_true")
    args = parser.parse_args()
    root = args.dir or Path(tempfile.mkdtemp(prefix="atcrf-bench-"))
    if not (root / workspace.CONFIG_FILE).is_file():
        corpus = {
            "subjects": [int(x) for x in args.subjects.split(",")],
            "activities": args.activities.split(","),
            "videos_per_activity": args.videos_per_activity,
            "depth": args.depth,
        }
        workspace.init(root, [simulation_source(corpus)])
    ws = workspace.load(root)

    started = time.perf_counter()
    first = workflow.run(ws, workflow.RunOptions(executor="process", jobs=args.jobs, quiet=True))
    first_wall = time.perf_counter() - started
    per_step: dict[str, list[float]] = defaultdict(list)
    for outcome in first.outcomes:
        if outcome.status == "ran":
            per_step[outcome.id[0]].append(outcome.seconds)

    started = time.perf_counter()
    again = workflow.run(ws, workflow.RunOptions(quiet=True))
    noop_in_process = time.perf_counter() - started
    started = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "pipeline.cli", "run", "--workspace", str(root), "--quiet"],
        cwd=REPO,
        check=True,
        capture_output=True,
    )
    noop_command = time.perf_counter() - started

    sessions = len({o.id[1] for o in first.outcomes})
    print(
        f"pipeline benchmark: {sessions} simulated sessions, depth images {'on' if args.depth else 'off'}, "
        f"process executor, {first.as_dict()['steps']} step instances, workspace {root}"
    )
    print(f"{'stage':<10} {'instances':>9} {'total s':>9} {'mean s':>8} {'max s':>7}")
    for step, secs in per_step.items():
        print(f"{step:<10} {len(secs):>9} {sum(secs):>9.2f} {sum(secs) / len(secs):>8.3f} {max(secs):>7.3f}")
    print(f"{'first run':<10} {'':>9} {first_wall:>9.2f}   wall ({first.line()})")
    print(f"{'no-op':<10} {'':>9} {noop_in_process:>9.2f}   wall, in process ({again.line()})")
    print(f"{'no-op':<10} {'':>9} {noop_command:>9.2f}   wall, `atcrf run` command (goal <= 3 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
