"""`atcrf inspect FILE [--json]`: topics, schemas, encodings, counts, time range, session info."""

from __future__ import annotations

import argparse
import json

from pipeline.commands import options


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "inspect",
        help="summarise an MCAP file or a ROS 1/ROS 2 bag",
        description="Topics, schema names, encodings, message counts and time range of any MCAP file, ROS 1 bag or "
        "ROS 2 bag folder; for a session MCAP also its session info. With --json, one object with the keys topics, "
        "start_ns, end_ns, message_count, session, ... Exit 0 for a readable file, 1 otherwise.",
    )
    options.add_data_input(
        p,
        "FILE",
        "an .mcap file, a .bag file or a ROS 2 bag folder",
        help="an .mcap file, a .bag file or a ROS 2 bag folder",
    )
    options.add_json(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from stages.inspect import format_inspection, inspect_file

    inspection = inspect_file(args.file)
    print(json.dumps(inspection.to_json(), indent=2, allow_nan=True) if args.json else format_inspection(inspection))
    return 0
