"""`atcrf gc`: remove cache entries that no current step key uses."""

from __future__ import annotations

import json

from pipeline.commands import options
from stages.errors import EXIT_OK


def register(sub) -> None:
    p = sub.add_parser("gc", help="remove cache entries no current step key uses")
    options.add_workspace(p)
    p.add_argument("--dry-run", action="store_true", help="only list what would be removed")
    options.add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from pipeline import workflow, workspace
    from pipeline.engine.store import Store

    ws = workspace.load(args.workspace)
    unused = workflow.garbage(ws)
    store = Store(ws.cache_dir)
    size = 0
    for entry in unused:
        size += sum(o["size"] for o in entry.manifest.get("outputs", {}).values())
        if not args.dry_run:
            store.remove(entry)
    if args.json:
        doc = {"dry_run": args.dry_run, "entries": len(unused), "bytes": size}
        print(json.dumps(doc | {"removed": [str(e.path) for e in unused]}))
        return EXIT_OK
    verb = "would remove" if args.dry_run else "removed"
    print(f"{verb} {len(unused)} cache entr{'y' if len(unused) == 1 else 'ies'} ({size / 1e6:.1f} MB)")
    return EXIT_OK
