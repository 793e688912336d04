"""The whole benchmark from nothing: a simulated corpus, a workspace, two runs and the report.

    .venv/bin/python bench/benchmark.py [--out DIR] [--subjects LIST] [--activities LIST]
                                        [--videos-per-activity N] [--seed N] [--jobs N]

`atcrf init --simulate` over the default corpus (4 subjects x 10 activities x 3 videos, with
depth images; the options shrink it), then `atcrf run --jobs 2` through every step (simulating
is the run's first step, `simulate`), `atcrf report`, and `atcrf run` again with nothing changed.
Each is the `atcrf` command in a subprocess, as a user runs it. Prints the wall times, each step's
instances and summed task time from the catalog's `steps` table, the peak of the run's memory
summed over its process tree (the run, its forkserver and worker processes), polled from /proc,
and the steps the second run redid; the last line is one JSON object.
Goals on a 2-core machine: first run <= 600 s, peak RSS <= 2 GB, second run <= 3 s redoing nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GOALS = {"first_run_s": 600.0, "peak_rss_mb": 2048.0, "second_run_s": 3.0, "second_run_redone": 0}
POLL_S = 0.2


def atcrf(*args: str) -> list[str]:
    return [sys.executable, "-m", "pipeline.cli", *args]


def process_tree(root: int) -> list[int]:
    """`root` and its descendants, from the parent ids in /proc/*/stat."""
    children: dict[int, list[int]] = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            stat = Path(entry.path, "stat").read_text()
        except OSError:  # exited meanwhile
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])  # the command name may hold spaces and parentheses
        children.setdefault(ppid, []).append(int(entry.name))
    tree, todo = [], [root]
    while todo:
        pid = todo.pop()
        tree.append(pid)
        todo.extend(children.get(pid, []))
    return tree


def memory_kib(pid: int) -> tuple[int, int]:
    """(RSS, PSS) of one process in KiB; PSS shares each shared page among the processes mapping it."""
    values = {"Rss:": 0, "Pss:": 0}
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            key, _, rest = line.partition(" ")
            if key in values:
                values[key] = int(rest.split()[0])
    except (OSError, ValueError):  # exited meanwhile
        pass
    return values["Rss:"], values["Pss:"]


class TreeMemory:
    """Polls the summed RSS and PSS of a process tree every POLL_S seconds until stopped; keeps the peaks."""

    def __init__(self, root: int):
        self.root = root
        self.peak_rss_kib = 0
        self.peak_pss_kib = 0
        self.processes = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.poll, daemon=True)
        self.thread.start()

    def poll(self) -> None:
        while not self.stop.is_set():
            tree = process_tree(self.root)
            sums = [sum(values) for values in zip(*(memory_kib(pid) for pid in tree))]
            self.peak_rss_kib = max(self.peak_rss_kib, sums[0])
            self.peak_pss_kib = max(self.peak_pss_kib, sums[1])
            self.processes = max(self.processes, len(tree))
            self.stop.wait(POLL_S)

    def close(self) -> None:
        self.stop.set()
        self.thread.join()


def timed(command: list[str], watch: bool = False) -> tuple[float, TreeMemory | None]:
    """Run `command` (its output through), fail loudly on a non-zero exit; its wall time, and its
    tree's memory peaks when `watch`."""
    started = time.perf_counter()
    process = subprocess.Popen(command, cwd=REPO)
    memory = TreeMemory(process.pid) if watch else None
    code = process.wait()
    seconds = time.perf_counter() - started
    if memory is not None:
        memory.close()
    if code:
        raise SystemExit(f"benchmark: `{' '.join(command[2:])}` exited {code}")
    return seconds, memory


def query(ws: Path, sql: str) -> list[dict]:
    out = subprocess.run(
        atcrf("sql", "--workspace", str(ws), "--format", "json", sql), cwd=REPO, check=True, capture_output=True
    )
    return json.loads(out.stdout)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="the workspace folder, new or empty (default: a temporary one)")
    parser.add_argument("--subjects", help="simulated subjects, e.g. 1,3 (default: all four)")
    parser.add_argument("--activities", help="simulated activities, comma-separated (default: all ten)")
    parser.add_argument("--videos-per-activity", help="videos per subject and activity (default 3)")
    parser.add_argument("--seed", help="simulator seed (default 0)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes of the runs (default 2)")
    args = parser.parse_args()
    ws = (args.out or Path(tempfile.mkdtemp(prefix="atcrf-benchmark-"))).resolve()
    if ws.exists() and any(ws.iterdir()):
        parser.error(f"--out {ws}: not empty; the benchmark starts from nothing")
    corpus = [
        item
        for flag, value in (
            ("--subjects", args.subjects),
            ("--activities", args.activities),
            ("--videos-per-activity", args.videos_per_activity),
            ("--seed", args.seed),
        )
        if value is not None
        for item in (flag, value)
    ]
    os.environ.setdefault("PYTHONPATH", str(REPO))
    jobs = ("--jobs", str(args.jobs))
    load_before = os.getloadavg()
    init_s, _ = timed(atcrf("init", "--workspace", str(ws), "--simulate", *corpus))
    first_s, memory = timed(atcrf("run", "--workspace", str(ws), *jobs), watch=True)
    assert memory is not None
    load_after = os.getloadavg()
    report_s, _ = timed(atcrf("report", "--workspace", str(ws)))
    second_s, _ = timed(atcrf("run", "--workspace", str(ws), *jobs))

    first_id, second_id = (r["run_id"] for r in query(ws, "select run_id from runs order by run_id"))
    steps = query(
        ws,
        "select step, count(*) filter (where status = 'ran') as ran, count(*) as instances, "
        f"coalesce(sum(seconds) filter (where status = 'ran'), 0) as seconds from steps where run_id = {first_id} "
        "group by step order by min(finished_at)",
    )
    redone = query(ws, f"select count(*) as n from steps where run_id = {second_id} and status <> 'cached'")[0]["n"]
    sessions = query(ws, "select count(*) as n from sessions")[0]["n"]

    print(f"\nbenchmark: {sessions} simulated sessions (with depth), workspace {ws}, --jobs {args.jobs}")
    print(f"{'step':<22} {'ran':>5} {'of':>5} {'task s':>9}")
    for row in steps:
        print(f"{row['step']:<22} {row['ran']:>5} {row['instances']:>5} {row['seconds']:>9.1f}")
    task_s = sum(row["seconds"] for row in steps)
    print(f"{'all steps':<22} {'':>5} {'':>5} {task_s:>9.1f}  (summed over workers)")
    print(
        f"init {init_s:.1f} s; first run {first_s:.1f} s wall (goal <= {GOALS['first_run_s']:.0f}); "
        f"report {report_s:.1f} s"
    )
    rss_mb, pss_mb = memory.peak_rss_kib / 1024, memory.peak_pss_kib / 1024
    print(
        f"peak memory of the run's process tree (up to {memory.processes} processes): RSS {rss_mb:.0f} MB "
        f"(goal <= {GOALS['peak_rss_mb']:.0f}), PSS {pss_mb:.0f} MB"
    )
    print(f"second run: {second_s:.2f} s wall (goal <= {GOALS['second_run_s']:.0f}), {redone} steps redone (goal 0)")
    print(
        "load average (1, 5, 15 min) before / after the first run: "
        + " / ".join(", ".join(f"{x:.2f}" for x in load) for load in (load_before, load_after))
    )
    result = {
        "sessions": sessions,
        "jobs": args.jobs,
        "init_s": round(init_s, 1),
        "first_run_s": round(first_s, 1),
        "report_s": round(report_s, 1),
        "steps": {row["step"]: {"ran": row["ran"], "task_s": round(row["seconds"], 1)} for row in steps},
        "peak_rss_mb": round(rss_mb),
        "peak_pss_mb": round(pss_mb),
        "second_run_s": round(second_s, 2),
        "second_run_redone": redone,
        "load_before": [round(x, 2) for x in load_before],
        "load_after": [round(x, 2) for x in load_after],
        "goals_met": {
            "first_run_s": first_s <= GOALS["first_run_s"],
            "peak_rss_mb": rss_mb <= GOALS["peak_rss_mb"],
            "second_run_s": second_s <= GOALS["second_run_s"],
            "second_run_redone": redone == GOALS["second_run_redone"],
        },
        "workspace": str(ws),
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
