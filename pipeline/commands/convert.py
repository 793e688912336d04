"""`atcrf convert SOURCE ...`: recordings to canonical session MCAPs, one per session.

Each source kind is a sub-command (`cad120` here; others add theirs with `register_source`).
They share the reporting: one line per problem, then one summary line; exit 0 when everything
converted cleanly, 1 when some input was invalid (the valid sessions are still written). A damaged
recording is read as far as valid and what it lost printed on stderr (exit 0), or with --strict
refused (exit 1).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

from pipeline.commands import options
from pipeline.commands.options import existing_file, positive
from stages.errors import EXIT_INPUT, EXIT_OK, UsageError

DEFAULT_RATE_HZ = 14.0  # stages.ingest.cad120.DEFAULT_RATE_HZ (not imported: keeps --help fast)
DEFAULT_DEPTH_SCALE = 1.0  # stages.ingest.cad120.DEFAULT_DEPTH_SCALE


@dataclass(frozen=True)
class Outcome:
    """What converting one session gave: frames written (None when nothing was) and problems."""

    source: str
    frames: int | None
    problems: tuple[str, ...]
    recoveries: tuple[str, ...] = ()  # read as far as valid from damaged input: said on stderr, not a failure


def report_outcomes(
    outcomes: list[Outcome],
    out_dir: Path,
    seconds: float,
    kind: str = "sessions",
    as_json: bool = False,
    summary: list[str] | None = None,
) -> int:
    """Print each problem on stderr and a summary on stdout (with as_json, one JSON document
    with the summary lines, the totals and each outcome); the exit code of the conversion."""
    problems = [p for o in outcomes for p in o.problems]
    for line in [r for o in outcomes for r in o.recoveries] + problems:
        print(line, file=sys.stderr)
    converted = [o for o in outcomes if o.frames is not None]
    frames = sum(o.frames for o in converted)
    if as_json:
        doc = {"out": str(out_dir), "kind": kind, "converted": len(converted), "total": len(outcomes)}
        doc |= {"frames": frames, "seconds": round(seconds, 3), "problems": problems, "summary": summary or []}
        print(json.dumps(doc | {"outcomes": [asdict(o) for o in outcomes]}, indent=1))
        return EXIT_INPUT if problems else EXIT_OK
    for line in summary or ():
        print(line)
    rate = f", {frames / seconds:.0f} frames/s" if seconds > 0 else ""
    print(
        f"converted {len(converted)} of {len(outcomes)} {kind} ({frames} frames) into {out_dir} "
        f"in {seconds:.1f} s{rate}; {len(problems)} problem{'s' * (len(problems) != 1)}"
    )
    return EXIT_INPUT if problems else EXIT_OK


def run_parallel(task: Callable, items: Iterable, jobs: int, kind: str = "items") -> list:
    """task(item) for each item, in order; in a process pool when jobs > 1. On a terminal, a
    progress count on stderr."""
    items = list(items)
    if jobs <= 1 or len(items) <= 1:
        return _with_progress(map(task, items), len(items), kind)
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=min(jobs, len(items))) as pool:
        return _with_progress(pool.map(task, items), len(items), kind)


def _with_progress(results: Iterable, total: int, kind: str) -> list:
    shown = sys.stderr.isatty()
    done = []
    for result in results:
        done.append(result)
        if shown:
            print(f"\r{len(done)} of {total} {kind}", end="", file=sys.stderr, flush=True)
    if shown:
        print("\r\033[K", end="", file=sys.stderr, flush=True)
    return done


def register(subparsers) -> None:
    parser = subparsers.add_parser("convert", help="convert recordings to session MCAP files", description=__doc__)
    sources = parser.add_subparsers(dest="source", metavar="SOURCE", required=True)
    register_cad120(sources)
    register_rosbag(sources)


def register_cad120(sources) -> None:
    p = sources.add_parser(
        "cad120",
        help="a CAD-120 folder (real or simulated)",
        description="Convert every video below ROOT to OUT/<SubjectN>/<activity>/<video_id>.mcap. Objects are "
        "lifted to 3D from Depth_<f>.png (or, without them, from <video_id>_rgbd.txt); a depth scale that puts "
        "held objects away from the hand is reported. Exit 0 when every video converted, 1 when some input was "
        "invalid (the valid videos are still written), 2 on usage errors.",
    )
    options.add_data_input(
        p,
        "ROOT",
        "a CAD-120 root holding Subject<N>_annotations folders",
        help="folder holding Subject<N>_annotations (or up to two folders above them)",
    )
    options.add_out(p, "a folder (created)")
    options.add_jobs(p, "videos converted in parallel (default 1)")
    p.add_argument(
        "--rate",
        type=positive(float),
        default=DEFAULT_RATE_HZ,
        metavar="HZ",
        help="frame rate for the time stamps (default 14)",
    )
    p.add_argument(
        "--depth-scale",
        type=positive(float),
        default=DEFAULT_DEPTH_SCALE,
        metavar="X",
        help="millimetres per unit of the depth PNGs (default 1; not settled for the real dataset, "
        "one public reader uses 1/12.5)",
    )
    add_strict(p)
    options.add_json(p)
    p.set_defaults(func=run_cad120)


@dataclass(frozen=True)
class Cad120Task:
    """One video's conversion, picklable for the process pool."""

    out_dir: Path
    rate_hz: float
    depth_scale: float
    strict: bool = False

    def __call__(self, ref) -> Outcome:
        from stages.errors import InputError
        from stages.ingest.cad120 import convert_video, output_path

        out = output_path(self.out_dir, ref)
        try:
            result = convert_video(ref, out, self.rate_hz, self.depth_scale, self.strict)
        except InputError as exc:
            out.unlink(missing_ok=True)  # a stale file from an earlier run would pass for this input
            return Outcome(str(ref.skeleton_path), None, (str(exc),))
        return Outcome(str(ref.skeleton_path), result.frames, result.problems, result.recoveries)


def run_cad120(args: argparse.Namespace) -> int:
    from stages.ingest.cad120 import LayoutError, find_videos

    try:
        refs = find_videos(args.root)
    except LayoutError as exc:
        raise UsageError(str(exc)) from None
    if not refs:
        raise UsageError(
            f"{args.root}: no videos in its Subject<N>_annotations folders (expected <activity>/<video_id>.txt files)"
        )
    started = time.perf_counter()
    outcomes = run_parallel(
        Cad120Task(args.out, args.rate, args.depth_scale, args.strict), refs, args.jobs, kind="videos"
    )
    return report_outcomes(outcomes, args.out, time.perf_counter() - started, kind="videos", as_json=args.json)


def register_rosbag(sources) -> None:
    p = sources.add_parser(
        "rosbag",
        help="a robot log: ROS1 .bag, ROS 2 bag directory, or bare .mcap/.db3",
        description="Convert a robot Kinect log (openni_tracker skeleton on /tf, vision_msgs detections on /objects) "
        "to DIR/<stem>.mcap. Untidiness (out-of-order and duplicate transforms, tracker losses, user id changes, "
        "clock jumps) is handled and summarised; lost frames are marked, never interpolated.",
    )
    options.add_data_input(
        p,
        "PATH",
        "a .bag file, a ROS 2 bag folder or a .mcap/.db3 file",
        help="the log: a .bag file, a ROS 2 bag directory, or a .mcap/.db3 file",
    )
    options.add_out(p, "a folder (created)")
    p.add_argument(
        "--profile",
        type=existing_file,
        metavar="FILE",
        help="TOML profile of topics, frame patterns and types (default: openni_tracker)",
    )
    p.add_argument(
        "--user", type=positive(int), metavar="N", help="tracked user id to follow (default: the one tracked longest)"
    )
    p.add_argument(
        "--rate",
        type=positive(float),
        metavar="HZ",
        help="nominal frame rate (default: the median frame step of the log)",
    )
    add_strict(p)
    options.add_json(p)
    p.set_defaults(func=run_rosbag)


def add_strict(p) -> None:
    p.add_argument(
        "--strict",
        action="store_true",
        help="refuse a damaged recording (cut short, its index missing) instead of reading it as far as valid",
    )


def run_rosbag(args: argparse.Namespace) -> int:
    from stages.errors import InputError
    from stages.ingest.rosbag import convert_rosbag, session_output_path
    from stages.ingest.rosbag_profile import RosbagProfile

    try:
        profile = RosbagProfile.load(args.profile) if args.profile else None
    except InputError as exc:  # a bad profile is a configuration error
        raise UsageError(str(exc)) from None
    started = time.perf_counter()
    try:
        _, session, report = convert_rosbag(args.path, args.out, profile, args.user, args.rate, args.strict)
    except InputError as exc:
        session_output_path(args.path, args.out).unlink(missing_ok=True)  # a stale file would pass for this input
        outcome = Outcome(str(args.path), None, (str(exc),))
        summary = []
    else:
        summary = report.summary_lines()
        recoveries = () if report.recovery is None else (report.recovery.line(),)
        outcome = Outcome(str(args.path), session.n_frames, (), recoveries)
    seconds = time.perf_counter() - started
    return report_outcomes([outcome], args.out, seconds, kind="logs", as_json=args.json, summary=summary)
