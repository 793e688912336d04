"""`atcrf init --workspace DIR [--source KIND:PATH ...] [--simulate ...]`: create a workspace."""

from __future__ import annotations

import json
from pathlib import Path

from pipeline.commands import options
from pipeline.commands.options import at_least, int_list, name_list
from stages.errors import EXIT_OK, UsageError


def register(sub) -> None:
    p = sub.add_parser("init", help="create a workspace (atcrf.toml and .atcrf/) over some sources")
    options.add_workspace(p, create=True)
    p.add_argument(
        "deprecated_dir",
        nargs="?",
        type=options.folder_to_write,
        action=options.Deprecated,
        replaces="workspace",
        spelling=f"the positional DIR of `{p.prog}`",
        replacement="--workspace DIR",
        metavar="DIR",
    )
    p.add_argument(
        "--source",
        action="append",
        default=[],
        metavar="KIND:PATH",
        help="cad120:PATH (a CAD-120 root), rosbag:PATH (a bag or folder of bags) or mcap:PATH (session MCAPs); "
        "repeatable",
    )
    p.add_argument("--simulate", action="store_true", help="add a simulated CAD-120 corpus as a source")
    p.add_argument("--subjects", type=int_list, help="simulated subjects, e.g. 1,3,4,5 (default: all four)")
    p.add_argument("--activities", type=name_list, help="simulated activities, comma-separated (default: all ten)")
    p.add_argument(
        "--videos-per-activity", type=at_least(int, 1), help="simulated videos per subject and activity (default 3)"
    )
    p.add_argument("--seed", type=at_least(int, 0), help="simulator seed (default 0)")
    p.add_argument("--no-depth", action="store_true", help="simulate without depth images (much faster)")
    options.add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from pipeline import workspace
    from pipeline.sources import parse_source, simulation_source

    chosen = {k: getattr(args, k) for k in ("subjects", "activities", "videos_per_activity", "seed")}
    if not args.simulate and (any(v is not None for v in chosen.values()) or args.no_depth):
        raise UsageError("--subjects, --activities, --videos-per-activity, --seed and --no-depth need --simulate")
    sources = [parse_source(text, Path.cwd()) for text in args.source]
    if args.simulate:
        sources.append(
            simulation_source(
                {k: v for k, v in chosen.items() if v is not None} | ({"depth": False} if args.no_depth else {})
            )
        )
    ws = workspace.init(args.workspace, sources)
    if args.json:
        print(json.dumps({"workspace": str(ws.root), "sources": [s.as_toml() for s in ws.sources]}))
        return EXIT_OK
    plural = "s" if len(sources) != 1 else ""
    print(f"workspace {ws.root}: {len(sources)} source{plural}; next: atcrf run --workspace {ws.root}")
    return EXIT_OK
