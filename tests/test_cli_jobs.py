"""`atcrf run --jobs 2` without --executor: a pool of two worker processes (seen in /proc while it
runs), recorded in the ledger, and the same results bytes as `--jobs 1`."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from workspaces import atcrf

REPO = Path(__file__).resolve().parents[1]
SMALL = ["--subjects", "1,3", "--activities", "making_cereal", "--videos-per-activity", "1"]

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from /proc")


def processes() -> dict[int, tuple[int, str]]:
    """pid -> (parent pid, command line) of every process we may read."""
    found = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, IndexError, ValueError):
            continue  # gone meanwhile
        found[int(stat.parent.name)] = (ppid, cmdline)
    return found


def pool_workers(root: int) -> set[int]:
    """The process pool's workers below `root`: what its forkserver forked (pipeline.engine.executors)."""
    table = processes()
    below, frontier = set(), {root}
    while frontier:
        frontier = {pid for pid, (ppid, _) in table.items() if ppid in frontier}
        below |= frontier
    servers = {pid for pid in below if table[pid][0] == root and "forkserver" in table[pid][1]}
    return {pid for pid in below if table[pid][0] in servers}


def results(ws: Path) -> dict[str, bytes]:
    root = ws / "results"
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def run_watching_workers(ws: Path, *argv: str) -> tuple[int, set[int], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "pipeline.cli", "run", "--workspace", str(ws), "--quiet", *argv],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    seen: set[int] = set()
    while proc.poll() is None:
        seen |= pool_workers(proc.pid)
        time.sleep(0.02)
    out, err = proc.communicate()
    assert proc.returncode == 0, err
    return proc.returncode, seen, out


def test_two_jobs_run_two_workers_and_match_one_job(tmp_path, capsys):
    one, two = tmp_path / "one", tmp_path / "two"
    for ws in (one, two):
        assert atcrf(capsys, "init", "--workspace", ws, "--simulate", *SMALL, "--no-depth")[0] == 0
    _, serial_workers, _ = run_watching_workers(one, "--until", "frames", "--jobs", "1")
    _, workers, out = run_watching_workers(two, "--until", "frames", "--jobs", "2")
    assert out.strip() == "6 steps: 6 ran, 0 cached, 0 failed"
    assert serial_workers == set()
    assert len(workers) == 2
    assert results(two) == results(one)
    query = "select executor, jobs from runs"
    assert atcrf(capsys, "sql", "--workspace", one, query, "--format", "csv")[1].splitlines()[1:] == ["serial,1"]
    assert atcrf(capsys, "sql", "--workspace", two, query, "--format", "csv")[1].splitlines()[1:] == ["process,2"]


@pytest.mark.slow
def test_two_jobs_give_the_same_metrics_as_one_through_the_whole_pipeline(tmp_path, capsys):
    one, two = tmp_path / "one", tmp_path / "two"
    for ws in (one, two):
        assert atcrf(capsys, "init", "--workspace", ws, "--simulate", *SMALL)[0] == 0
        config = ws / "atcrf.toml"  # fewer cutting-plane iterations: quick on two training sessions
        config.write_text(config.read_text().replace("max_iterations = 300", "max_iterations = 40"))
    _, _, out_one = run_watching_workers(one, "--jobs", "1")
    _, workers, out_two = run_watching_workers(two, "--jobs", "2")
    assert out_one.split(":")[0] == out_two.split(":")[0] and len(workers) == 2
    metrics_one = {k: v for k, v in results(one).items() if k.startswith("metrics/")}
    assert metrics_one and metrics_one == {k: v for k, v in results(two).items() if k.startswith("metrics/")}
    assert results(two) == results(one)
