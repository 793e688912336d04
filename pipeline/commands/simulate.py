"""`atcrf simulate WORLD --out DIR ...`: write simulated recordings (the project's data without CAD-120).

Each kind of output is a sub-command: `cad120` here (the CAD-120 layout); others add theirs
beside it. Everything written is labelled as simulated.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from pipeline.commands import options
from pipeline.commands.options import at_least, in_range, int_list, name_list
from stages.errors import EXIT_OK, UsageError

DEFAULT_SUBJECTS = "1,3,4,5"
BAG_FORMATS = ("ros1", "ros2")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate", help="write simulated recordings (labelled as simulated)", description=__doc__
    )
    worlds = parser.add_subparsers(dest="world", metavar="WORLD", required=True)
    register_cad120(worlds)
    register_robot(worlds)


def register_cad120(worlds) -> None:
    p = worlds.add_parser(
        "cad120",
        help="a simulated corpus in the exact CAD-120 layout",
        description="Simulate a scripted world (CAD-120's ten activities by subjects of different height, speed "
        "and handedness, with tracker noise calibrated to the ATCRF paper) and write it in the CAD-120 layout "
        "under --out, with SIMULATED.txt there recording the configuration. Deterministic for --seed.",
    )
    options.add_out(p, "a folder (created)", deprecated_positional="OUT")
    p.add_argument(
        "--subjects",
        type=int_list,
        default=int_list(DEFAULT_SUBJECTS),
        metavar="LIST",
        help=f"comma-separated subject numbers (default {DEFAULT_SUBJECTS}; subject 3 is left-handed)",
    )
    p.add_argument(
        "--activities",
        type=name_list,
        metavar="LIST",
        help="comma-separated activity folder names or short names (default: all ten)",
    )
    p.add_argument(
        "--videos-per-activity",
        type=at_least(int, 1),
        default=3,
        metavar="N",
        help="videos per subject and activity (default 3)",
    )
    p.add_argument("--seed", type=at_least(int, 0), default=0, metavar="N", help="random seed (default 0)")
    p.add_argument("--no-depth", action="store_true", help="write no Depth_<f>.png images (much faster)")
    options.add_jobs(p, "videos simulated in parallel (default 1)")
    options.add_json(p)
    p.set_defaults(func=run_cad120)


def run_cad120(args: argparse.Namespace) -> int:
    from schemas.vocab import ACTIVITIES, normalise_activity
    from stages.ingest.simulate import SimulationConfig, simulate_cad120

    activities = ACTIVITIES
    if args.activities:
        resolved = [normalise_activity(a) for a in args.activities]
        unknown = [a for a, r in zip(args.activities, resolved) if r is None or a == "taking"]
        if unknown:
            raise UsageError(f"--activities: unknown {', '.join(unknown)} (expected some of {', '.join(ACTIVITIES)})")
        activities = tuple(dict.fromkeys(resolved))
    try:
        config = SimulationConfig(
            subjects=args.subjects,
            activities=activities,
            videos_per_activity=args.videos_per_activity,
            seed=args.seed,
            depth=not args.no_depth,
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    total = len(config.subjects) * len(config.activities) * config.videos_per_activity
    print(
        f"SIMULATED data (not CAD-120 recordings): {total} videos into {args.out}"
        f"{'' if config.depth else ' without depth images'}, seed {config.seed}",
        file=sys.stderr,
    )
    started = time.perf_counter()

    def progress(done: int, n: int) -> None:
        if sys.stderr.isatty():
            print(f"\r  {done}/{n} videos", end="" if done < n else "\n", file=sys.stderr)

    try:
        written = simulate_cad120(args.out, config, jobs=args.jobs, progress=progress)
    except FileExistsError as exc:
        raise UsageError(str(exc)) from None
    seconds = time.perf_counter() - started
    frames = sum(w.n_frames for w in written)
    if args.json:
        doc = {"simulated": True, "out": str(args.out), "videos": len(written), "frames": frames}
        print(json.dumps(doc | {"depth": config.depth, "seed": config.seed, "seconds": round(seconds, 3)}))
        return EXIT_OK
    print(
        f"simulated {len(written)} videos ({frames} frames{', with depth' if config.depth else ''}) into {args.out} "
        f"in {seconds:.1f} s, {frames / max(seconds, 1e-9):.0f} frames/s; "
        f"marked SIMULATED in {args.out / 'SIMULATED.txt'}"
    )
    return EXIT_OK


def register_robot(worlds) -> None:
    p = worlds.add_parser(
        "robot",
        help="simulated robot logs (ROS1 or ROS 2 bags) from the same scripted world",
        description="Record the scripted world as a robot's Kinect would: openni_tracker skeleton frames on /tf "
        "(30 Hz), vision_msgs detections on /objects, /camera/depth/camera_info, and the segment labels on "
        "/atcrf/simulated_ground_truth (flagged as simulated ground truth). Logs include the untidiness of real "
        "ones (out-of-order, duplicate and dropped transforms, a tracker loss, a bystander, a user id change, a "
        "clock jump). Writes robot_<n>_<activity>.bag (ros1) or robot_<n>_<activity>/ (ros2, MCAP storage) "
        "under --out. Deterministic for --seed.",
    )
    options.add_out(p, "a folder (created)", deprecated_positional="OUT")
    p.add_argument("--bag-format", choices=BAG_FORMATS, default="ros1", help="bag format (default ros1)")
    options.deprecated_option(p, "--format", "--bag-format", "bag_format", choices=BAG_FORMATS)
    p.add_argument("--count", type=at_least(int, 1), default=1, metavar="N", help="logs to write (default 1)")
    options.deprecated_option(p, "--sessions", "--count", "count", type=at_least(int, 1), metavar="N")
    p.add_argument("--seed", type=at_least(int, 0), default=0, metavar="N", help="random seed (default 0)")
    p.add_argument(
        "--untidiness",
        type=in_range(0, 0.5),
        default=0.01,
        metavar="RATE",
        help="share of /tf messages out of order and duplicated (default 0.01; 0: a tidy log)",
    )
    p.add_argument(
        "--scenario",
        choices=("pour", "door", "mixed"),
        help="the paper's robot experiment (section 8.4): pour-or-wait tasks with 4 'pour' instructions each, "
        "door tasks and distractors with 'door' instructions, or both alternately, on /instructions "
        "(default: none, the ten activities in turn)",
    )
    options.add_json(p)
    p.set_defaults(func=run_robot)


def run_robot(args: argparse.Namespace) -> int:
    from stages.ingest.robot_simulation import simulate_robot_logs

    print(
        f"SIMULATED data (not robot recordings): {args.count} {args.bag_format} logs into {args.out}, seed {args.seed}",
        file=sys.stderr,
    )
    started = time.perf_counter()
    logs = simulate_robot_logs(
        args.out, args.bag_format, args.count, args.seed, args.untidiness, scenario=args.scenario
    )
    seconds = time.perf_counter() - started
    frames = sum(log.frames for log in logs)
    instructions = sum(log.instructions for log in logs)
    if args.json:
        doc = {"simulated": True, "out": str(args.out), "logs": len(logs), "frames": frames}
        doc |= {"scenario": args.scenario, "instructions": instructions}
        print(json.dumps(doc | {"format": args.bag_format, "seed": args.seed, "seconds": round(seconds, 3)}))
        return EXIT_OK
    print(
        f"simulated {len(logs)} robot logs ({frames} frames at 30 Hz) into {args.out} in {seconds:.1f} s, "
        f"{frames / max(seconds, 1e-9):.0f} frames/s; ground truth on /atcrf/simulated_ground_truth"
        + (f"; {instructions} {args.scenario} instructions on /instructions" if args.scenario else "")
    )
    return EXIT_OK
