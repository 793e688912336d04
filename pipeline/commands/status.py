"""`atcrf status [--explain] [--json] [--until STEP]`: per step, how many instances are cached; with
--explain, for each one that is not, which ingredient of its key changed."""

from __future__ import annotations

import json
from collections import Counter

from pipeline.commands import options
from stages.errors import EXIT_OK


def register(sub) -> None:
    p = sub.add_parser("status", help="what is cached and what a run would redo")
    options.add_workspace(p)
    p.add_argument("--explain", action="store_true", help="name the changed ingredient of each stale instance")
    options.add_json(p)
    p.add_argument("--until", metavar="STEP", help="only this step and the steps it needs, as `run --until`")
    p.set_defaults(func=run)


def run(args) -> int:
    from pipeline import workflow, workspace

    ws = workspace.load(args.workspace)
    items, warnings = workflow.status(ws, explain=args.explain, until=args.until)
    per_step: dict[str, Counter] = {}
    for item in items:
        per_step.setdefault(item.id[0], Counter())[item.state] += 1
    fresh = workflow.up_to_date(items)
    if args.json:
        doc = {
            "up_to_date": fresh,
            "warnings": warnings,
            "steps": {
                name: {"total": sum(c.values()), **{s: c.get(s, 0) for s in ("cached", "stale", "waits")}}
                for name, c in per_step.items()
            },
        }
        if args.explain:
            doc["instances"] = [i.as_dict() for i in items if i.state != "cached"]
        print(json.dumps(doc, indent=1))
        return EXIT_OK
    for name, c in per_step.items():
        rest = ", ".join(f"{c[s]} {s}" for s in ("stale", "waits") if c.get(s))
        print(f"{name}: {c.get('cached', 0)} of {sum(c.values())} cached" + (f" ({rest})" if rest else ""))
    if args.explain:
        for item in items:
            if item.state != "cached":
                print(f"  {item.id[0]} {item.id[1]}: {'; '.join(item.reasons)}")
    for warning in warnings:
        print(f"warning: {warning}")
    print(
        "everything is up to date"
        if fresh
        else "a run would redo the instances above"
        if args.explain
        else "not up to date (see --explain)"
    )
    return EXIT_OK
