"""How the pipeline scales with the number of sessions: a simulated corpus per size, run to anticipate.

    .venv/bin/python bench/scale.py [--sizes 250,1000] [--subjects 1,3,4,5,6] [--seed N]
                                    [--jobs 2] [--until STEP] [--out DIR] [--resume]
                                    [--set STEP.KEY=VALUE ...]

For each size N, `atcrf init --simulate` over the subjects given (with depth images: the
features step needs the objects' 3D positions, which come from depth; all ten activities,
N / (subjects x 10) videos per subject and activity, so every size has the same subjects, folds
and mix of activities and only the videos per fold grow), then `atcrf run --until anticipate
--executor process --jobs 2` (then `--until frames`, for the frames and sessions tables the
queries read), each the `atcrf` command in a subprocess as a user runs it. Prints
per size: the run's wall time, wall and summed task seconds per session (growth is linear when
the per-session figures stay put across sizes; per-fold steps such as fit train on more sessions
as N grows), each step's task seconds per session, the peak memory of the run's process tree,
the size of catalog.duckdb and of the results/ tree its views read, and the time of three typical
queries of the catalog (a named query over the sessions, an aggregate over every frame, top-1
anticipation accuracy), each the best of three runs through catalog.query.run_query, as `atcrf
sql` runs them. `--set` writes a step parameter into each workspace's atcrf.toml before the run
(a TOML value: `--set anticipate.methods='["markov"]'`), as a user edits it, to measure a lighter
configuration; the settings are in the JSON. `--resume` continues in the workspaces of an
earlier run of the same command that was stopped (killed, a full disk): `atcrf run` takes what
they cached, each step's task seconds are those of the run that computed it, and the wall time
and memory are this run's only, so no wall growth is given. The last line is one JSON object.
Figures are printed, not asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.benchmark import atcrf, query, timed  # noqa: E402
from catalog.query import run_query  # noqa: E402
from pipeline.steps import PIPELINE  # noqa: E402
from pipeline.workspace import CONFIG_FILE, Workspace, load  # noqa: E402
from schemas.vocab import ACTIVITIES  # noqa: E402
from stages.errors import UsageError  # noqa: E402

QUERIES = {
    "sessions_per_subject": "select * from sessions_per_subject",
    "frames_per_activity": (
        "select activity, count(*) as frames, avg(case when tracked then 1.0 else 0.0 end) as tracked "
        "from frames group by activity order by activity"
    ),
    "anticipation_top1": (
        "select method, horizon_s, sum((last_frame - first_frame + 1) * (sub_activity = truth)::int) "
        "/ sum(last_frame - first_frame + 1) as accuracy from anticipations "
        "where rank = 0 and truth is not null group by all order by all"
    ),
}
REPEATS = 3


def int_list(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected integers separated by commas") from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected positive integers")
    return values


def setting(text: str) -> tuple[str, str, Any]:
    """STEP.KEY=VALUE, VALUE a TOML value (a bare word is taken as a string)."""
    name, sep, value = text.partition("=")
    step, dot, key = name.strip().partition(".")
    if not sep or not dot or not step or not key:
        raise argparse.ArgumentTypeError(f"{text!r}: expected STEP.KEY=VALUE")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value
    return step, key.strip(), parsed


def with_settings(workspace: Workspace, settings: list[tuple[str, str, Any]]) -> Workspace:
    """The workspace with the settings in its [steps.*], checked as `atcrf run` checks them."""
    for step, key, value in settings:
        workspace.steps.setdefault(step, {})[key] = value
    workspace.check_step_params()
    return workspace


def effective_config(workspace: Workspace) -> tuple[Any, ...]:
    """What a workspace runs: its sources and every step's parameters, defaults filled in (an
    atcrf.toml written before a parameter existed runs that parameter's default)."""
    given = workspace.step_params()
    params = {step.name: step.resolve_params(given.get(step.name, {})) for step in PIPELINE}
    return workspace.sources, workspace.fold_scheme, params


def videos_per_activity(size: int, subjects: int) -> int:
    per_video = subjects * len(ACTIVITIES)
    if size % per_video:
        raise SystemExit(
            f"scale: size {size} is not a multiple of {per_video} (subjects x {len(ACTIVITIES)} activities): "
            "choose sizes that are, or other --subjects"
        )
    return size // per_video


def tree_bytes(root: Path) -> int:
    """Bytes of the distinct files below root (results/ holds hard links into the cache)."""
    seen: set[tuple[int, int]] = set()
    total = 0
    for p in root.rglob("*"):
        st = p.stat()
        if p.is_file() and (st.st_dev, st.st_ino) not in seen:
            seen.add((st.st_dev, st.st_ino))
            total += st.st_size
    return total


def query_seconds(ws: Path, sql: str) -> tuple[float, int]:
    """Best of REPEATS wall times of one query, and its row count."""
    best, rows = float("inf"), 0
    for _ in range(REPEATS):
        started = time.perf_counter()
        _, result = run_query(ws / "catalog.duckdb", sql)
        best = min(best, time.perf_counter() - started)
        rows = len(result)
    return best, rows


def measure(
    ws: Path, size: int, subjects: str, seed: int, jobs: int, until: str, settings: list[tuple[str, str, Any]]
) -> dict:
    videos = videos_per_activity(size, len(subjects.split(",")))
    corpus = ["--subjects", subjects, "--videos-per-activity", str(videos), "--seed", str(seed)]
    resumed = (ws / CONFIG_FILE).exists()
    with tempfile.TemporaryDirectory() as scratch:
        fresh = ws if not resumed else Path(scratch) / ws.name
        init_s, _ = timed(atcrf("init", "--workspace", str(fresh), "--simulate", *corpus))
        if settings:
            with_settings(load(fresh), settings).save()
        if resumed and effective_config(load(fresh)) != effective_config(load(ws)):
            raise SystemExit(f"scale: {ws / CONFIG_FILE} is not what this command writes: another corpus or settings")
    run = atcrf("run", "--workspace", str(ws), "--until", until, "--executor", "process", "--jobs", str(jobs))
    run_s, memory = timed([*run, "--quiet"], watch=True)
    assert memory is not None
    run_id = query(ws, "select max(run_id) as id from runs")[0]["id"]
    # frames and sessions are no ancestors of anticipate: their tables, for the queries
    tables = atcrf("run", "--workspace", str(ws), "--until", "frames", "--executor", "process", "--jobs", str(jobs))
    frames_s, _ = timed([*tables, "--quiet"])
    sessions = size
    # each result's task seconds from the run that computed it: this one, or an earlier one resumed
    steps = query(
        ws,
        "with computed as (select key, min(run_id) as run_id, any_value(seconds) as seconds from steps "
        "where status = 'ran' group by key) "
        "select s.step, count(*) as instances, count(*) filter (where c.run_id < s.run_id) as earlier, "
        "count(*) filter (where c.key is null) as unmeasured, coalesce(sum(c.seconds), 0) as seconds "
        f"from steps s left join computed c using (key) where s.run_id = {run_id} "
        "group by s.step order by min(s.finished_at)",
    )
    failed = query(ws, f"select count(*) as n from steps where run_id = {run_id} and status = 'failed'")[0]["n"]
    task_s = sum(row["seconds"] for row in steps)
    queries = {}
    for name, sql in QUERIES.items():
        seconds, rows = query_seconds(ws, sql)
        queries[name] = {"ms": round(seconds * 1000, 1), "rows": rows}
    return {
        "sessions": sessions,
        "videos_per_activity": videos,
        "init_s": round(init_s, 1),
        "run_s": round(run_s, 1),
        "frames_run_s": round(frames_s, 1),
        "run_s_per_session": round(run_s / sessions, 3),
        "task_s": round(task_s, 1),
        "task_s_per_session": round(task_s / sessions, 3),
        "resumed": resumed,
        "steps": {
            row["step"]: {
                "instances": row["instances"],
                "task_s_per_session": round(row["seconds"] / sessions, 4),
                **({"in_earlier_runs": row["earlier"]} if row["earlier"] else {}),
                **({"unmeasured": row["unmeasured"]} if row["unmeasured"] else {}),
            }
            for row in steps
        },
        "failed_steps": failed,
        "peak_rss_mb": round(memory.peak_rss_kib / 1024),
        "peak_pss_mb": round(memory.peak_pss_kib / 1024),
        "catalog_mb": round((ws / "catalog.duckdb").stat().st_size / 1e6, 2),
        "results_mb": round(tree_bytes(ws / "results") / 1e6, 1),
        "queries": queries,
        "workspace": str(ws),
    }


def show(by_size: dict[int, dict]) -> None:
    sizes = list(by_size)
    print(f"\nscale: {', '.join(str(by_size[n]['sessions']) for n in sizes)} simulated sessions (with depth)")
    print(f"{'':<30}" + "".join(f"{n:>12}" for n in sizes))
    rows = [
        ("run wall s", "run_s", ".1f"),
        ("run wall s per session", "run_s_per_session", ".3f"),
        ("task s (all workers)", "task_s", ".1f"),
        ("task s per session", "task_s_per_session", ".3f"),
        ("peak RSS MB (process tree)", "peak_rss_mb", "d"),
        ("peak PSS MB", "peak_pss_mb", "d"),
        ("catalog.duckdb MB", "catalog_mb", ".2f"),
        ("results/ MB", "results_mb", ".1f"),
        ("failed steps", "failed_steps", "d"),
    ]
    for label, key, fmt in rows:
        print(f"{label:<30}" + "".join(f"{by_size[n][key]:>12{fmt}}" for n in sizes))
    print(f"{'resumed (wall, memory: this run)':<30}" + "".join(f"{str(by_size[n]['resumed']):>12}" for n in sizes))
    step_names = list(dict.fromkeys(s for n in sizes for s in by_size[n]["steps"]))
    print("task s per session, by step:")
    for step in step_names:
        cells = [by_size[n]["steps"].get(step, {}).get("task_s_per_session") for n in sizes]
        print(f"  {step:<28}" + "".join(f"{'-' if c is None else f'{c:.4f}':>12}" for c in cells))
    print("queries, best of 3 (ms; rows):")
    for name in QUERIES:
        cells = [by_size[n]["queries"][name] for n in sizes]
        print(f"  {name:<28}" + "".join(f"{c['ms']:>7.1f}; {c['rows']:>3}" for c in cells))
    if len(sizes) > 1:
        first, last = by_size[sizes[0]], by_size[sizes[-1]]
        wall = (
            "wall - (a run resumed), "
            if first["resumed"] or last["resumed"]
            else f"wall {last['run_s_per_session'] / first['run_s_per_session']:.2f}, "
        )
        print(
            f"per-session cost at {sizes[-1]} / at {sizes[0]} sessions: {wall}task "
            f"{last['task_s_per_session'] / first['task_s_per_session']:.2f} (1.00 = linear growth)"
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int_list, default=[250, 1000], help="sessions per corpus (default 250,1000)")
    parser.add_argument("--subjects", default="1,3,4,5,6", help="simulated subjects, the same at every size")
    parser.add_argument("--seed", type=int, default=0, help="simulator seed (default 0)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes of the process executor (default 2)")
    parser.add_argument("--until", default="anticipate", help="the last step run (default anticipate)")
    parser.add_argument(
        "--set",
        dest="settings",
        type=setting,
        action="append",
        default=[],
        metavar="STEP.KEY=VALUE",
        help="a step parameter written into atcrf.toml before the run (repeatable)",
    )
    parser.add_argument("--out", type=Path, help="a new or empty folder for the workspaces (default: a temporary one)")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="reuse the workspaces --out holds from an earlier run of this command (stopped by a kill or a full disk)",
    )
    args = parser.parse_args()
    int_list(args.subjects)
    for size in args.sizes:
        videos_per_activity(size, len(args.subjects.split(",")))  # refuse a bad size before any run
    try:
        with_settings(Workspace(Path(), []), args.settings)  # refuse a bad setting before any run
    except UsageError as e:
        parser.error(str(e))
    out = (args.out or Path(tempfile.mkdtemp(prefix="atcrf-scale-"))).resolve()
    if out.exists() and any(out.iterdir()) and not args.resume:
        parser.error(f"--out {out}: not empty; each size starts from nothing (or --resume)")
    os.environ.setdefault("PYTHONPATH", str(REPO))
    load_before = os.getloadavg()
    by_size = {}
    for n in args.sizes:
        by_size[n] = measure(out / f"n{n}", n, args.subjects, args.seed, args.jobs, args.until, args.settings)
        print(f"scale: {n} sessions measured: {json.dumps(by_size[n])}", file=sys.stderr, flush=True)
    load_after = os.getloadavg()
    show(by_size)
    print(
        "load average (1, 5, 15 min) before / after: "
        + " / ".join(", ".join(f"{x:.2f}" for x in load) for load in (load_before, load_after))
    )
    result = {
        "sizes": args.sizes,
        "subjects": args.subjects,
        "seed": args.seed,
        "jobs": args.jobs,
        "until": args.until,
        "settings": {f"{step}.{key}": value for step, key, value in args.settings},
        "by_size": {str(n): v for n, v in by_size.items()},
        "load_before": [round(x, 2) for x in load_before],
        "load_after": [round(x, 2) for x in load_after],
    }
    if len(args.sizes) > 1:
        first, last = by_size[args.sizes[0]], by_size[args.sizes[-1]]
        growth = {"task": round(last["task_s_per_session"] / first["task_s_per_session"], 3)}
        if not (first["resumed"] or last["resumed"]):  # a resumed run's wall time leaves out earlier runs'
            growth["wall"] = round(last["run_s_per_session"] / first["run_s_per_session"], 3)
        result["per_session_growth"] = growth
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
