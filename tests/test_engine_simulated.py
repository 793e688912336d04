"""The engine over simulated and CAD-120 sources, through the command line: re-runs redo only
what changed, a killed run resumes, concurrent runs agree, executors agree, failures isolate."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from workspaces import atcrf

from pipeline.cli import main

REPO = Path(__file__).resolve().parents[1]
SMALL = ["--subjects", "1,3", "--activities", "making_cereal", "--videos-per-activity", "2", "--no-depth"]


def spawn(*argv) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "pipeline.cli", *map(str, argv)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def committed_entries(cache: Path) -> list[Path]:
    """Entry folders in place (a temporary folder may hold a manifest just before its rename)."""
    return [p.parent for p in cache.glob("*/*/manifest.json") if not p.parent.name.startswith(".")]


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def results(ws: Path) -> dict[str, bytes]:
    root = ws / "results"
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def simulated_workspace(path: Path, capsys, *options) -> Path:
    code, _, err = atcrf(capsys, "init", path, "--simulate", *(options or SMALL))
    assert code == 0, err
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict[str, bytes]:
    """The results of one uninterrupted serial run over the small simulated corpus."""
    ws = tmp_path_factory.mktemp("reference") / "ws"
    assert main(["init", str(ws), "--simulate", *SMALL]) == 0
    assert main(["run", "--until", "frames", "--workspace", str(ws), "--quiet"]) == 0
    return results(ws)


def test_first_run_then_nothing_to_do(tmp_path, capsys, reference):
    ws = simulated_workspace(tmp_path / "ws", capsys)
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--quiet")
    assert (code, out.strip()) == (0, "12 steps: 12 ran, 0 cached, 0 failed")
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--quiet")
    assert out.strip() == "12 steps: 0 ran, 12 cached, 0 failed"
    code, out, _ = atcrf(capsys, "status", "--until", "frames", "--workspace", ws, "--explain")
    assert "everything is up to date" in out
    assert results(ws) == reference
    code, out, _ = atcrf(
        capsys,
        "sql",
        "--workspace",
        ws,
        "select subject, count(*) from sessions group by 1 order by 1",
        "--format",
        "json",
    )
    assert json.loads(out) == [{"subject": "Subject1", "count_star()": 2}, {"subject": "Subject3", "count_star()": 2}]


def test_parameter_change_reruns_that_step_and_dependents(tmp_path, capsys):
    ws = simulated_workspace(tmp_path / "ws", capsys)
    atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--quiet")
    toml = ws / "atcrf.toml"
    toml.write_text(toml.read_text().replace("rate_hz = 14.0", "rate_hz = 10.0"))
    code, out, _ = atcrf(capsys, "status", "--until", "frames", "--workspace", ws, "--explain", "--json")
    doc = json.loads(out)
    assert doc["steps"]["simulate"]["cached"] == 4 and doc["steps"]["convert"]["stale"] == 4
    assert {tuple(i["reasons"]) for i in doc["instances"] if i["step"] == "convert"} == {
        ("parameter rate_hz: 14.0 -> 10.0",)
    }
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--json", "--quiet")
    assert {k: json.loads(out)[k] for k in ("ran", "cached")} == {"ran": 8, "cached": 4}
    code, out, _ = atcrf(capsys, "sql", "--workspace", ws, "select distinct rate_hz from sessions", "--format", "csv")
    assert out.splitlines()[1:] == ["10.0"]


def test_simulator_parameter_reruns_every_chain_and_is_named(tmp_path, capsys):
    ws = simulated_workspace(tmp_path / "ws", capsys)
    atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--quiet")
    toml = ws / "atcrf.toml"
    # only the [[source]] table's seed (it comes first): label's and segment's have one too
    toml.write_text(toml.read_text().replace("seed = 0", "seed = 0\nhand_noise_m = 0.05", 1))
    code, out, _ = atcrf(capsys, "status", "--until", "frames", "--workspace", ws, "--explain")
    assert "parameter hand_noise_m: 0.026 -> 0.05" in out


@pytest.fixture
def cad120_workspace(tmp_path, capsys) -> tuple[Path, Path]:
    from stages.ingest.simulate import SimulationConfig, simulate_cad120

    corpus = tmp_path / "CAD-120"
    simulate_cad120(
        corpus,
        SimulationConfig(
            subjects=(1,), activities=("making_cereal", "stacking_objects"), videos_per_activity=1, depth=False
        ),
    )
    ws = tmp_path / "ws"
    assert atcrf(capsys, "init", ws, "--source", f"cad120:{corpus}")[0] == 0
    return ws, corpus


def skeleton_files(corpus: Path) -> list[Path]:
    return sorted(p for p in corpus.rglob("Subject1_annotations/*/*.txt") if p.stem.isdigit())


def test_touch_reruns_nothing_and_one_video_reruns_its_chain(cad120_workspace, capsys):
    ws, corpus = cad120_workspace
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--quiet")
    assert out.strip() == "4 steps: 4 ran, 0 cached, 0 failed"
    for path in corpus.rglob("*.txt"):
        os.utime(path, ns=(time.time_ns(), time.time_ns()))
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--quiet")
    assert out.strip() == "4 steps: 0 ran, 4 cached, 0 failed"
    first = skeleton_files(corpus)[0]
    lines = first.read_text().splitlines()
    lines[3] = lines[3].replace("1", "2", 1)  # one number of one frame of one video
    first.write_text("\n".join(lines) + "\n")
    code, out, _ = atcrf(capsys, "status", "--until", "frames", "--workspace", ws, "--explain")
    assert f"convert {first.stem}: input source changed" in out
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--json", "--quiet")
    assert {k: json.loads(out)[k] for k in ("ran", "cached")} == {"ran": 2, "cached": 2}
    code, out, _ = atcrf(
        capsys,
        "sql",
        "--workspace",
        ws,
        "select target from steps where run_id = 3 and status = 'ran' group by 1",
        "--format",
        "csv",
    )
    assert out.splitlines()[1:] == [first.stem]


def test_corrupt_video_fails_alone_with_the_readers_message(cad120_workspace, capsys):
    ws, corpus = cad120_workspace
    bad = skeleton_files(corpus)[1]
    bad.write_text("this is not a skeleton file\n")
    code, out, err = atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--quiet")
    assert code == 1 and out.strip() == "4 steps: 2 ran, 0 cached, 2 failed"
    code, out, _ = atcrf(capsys, "status", "--until", "frames", "--workspace", ws, "--explain")
    assert f"convert {bad.stem}: failed in run 1: {bad}" in out
    code, out, _ = atcrf(
        capsys, "sql", "--workspace", ws, "select * from steps where status = 'failed'", "--format", "json"
    )
    rows = {r["step"]: r for r in json.loads(out)}
    assert rows["convert"]["target"] == bad.stem and str(bad) in rows["convert"]["error"]
    assert rows["frames"]["error"] == f"not run: upstream convert {bad.stem} failed"
    code, out, _ = atcrf(capsys, "sql", "--workspace", ws, "select session_id from sessions", "--format", "csv")
    assert out.splitlines()[1:] == [skeleton_files(corpus)[0].stem]


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "Ctrl-C"])
def test_killed_run_then_rerun_completes_identically(tmp_path, capsys, reference, sig):
    ws = simulated_workspace(tmp_path / "ws", capsys)
    proc = spawn("run", "--until", "frames", "--workspace", ws, "--executor", "process", "--jobs", "2", "--quiet")
    cache = ws / ".atcrf" / "cache"
    deadline = time.time() + 60
    while time.time() < deadline and not committed_entries(cache):
        time.sleep(0.02)
    os.killpg(proc.pid, sig)
    assert proc.wait() == (-signal.SIGKILL if sig == signal.SIGKILL else 130)
    while group_alive(proc.pid):  # the workers die with it; wait until they are reaped
        time.sleep(0.02)
    committed = len(committed_entries(cache))
    assert 1 <= committed < 12  # killed part-way
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--quiet", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["cached"] == committed and doc["ran"] == 12 - committed
    assert not list(cache.glob("*/.tmp-*"))
    assert all((p / "manifest.json").is_file() for p in cache.glob("*/*") if not p.name.startswith("."))
    assert results(ws) == reference
    code, out, _ = atcrf(
        capsys, "sql", "--workspace", ws, "select run_id, status from runs order by 1", "--format", "csv"
    )
    assert out.splitlines()[1:] == ["1,interrupted", "2,finished"]


def test_two_runs_at_once_both_succeed_identically(tmp_path, capsys, reference):
    ws = simulated_workspace(tmp_path / "ws", capsys)
    procs = [spawn("run", "--until", "frames", "--workspace", ws, "--quiet", "--json") for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert sum(json.loads(o)["steps"] for o, _ in outs) == 24
    assert results(ws) == reference
    code, out, _ = atcrf(capsys, "sql", "--workspace", ws, "select run_id from runs order by 1", "--format", "csv")
    assert out.splitlines()[1:] == ["1", "2"]


def test_process_pool_matches_serial(tmp_path, capsys, reference):
    ws = simulated_workspace(tmp_path / "ws", capsys)
    assert (
        atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--executor", "process", "--jobs", "2", "--quiet")[
            0
        ]
        == 0
    )
    assert results(ws) == reference


@pytest.mark.slow
def test_dask_local_cluster_matches_serial(tmp_path, capsys, reference):
    pytest.importorskip("distributed")
    ws = simulated_workspace(tmp_path / "ws", capsys)
    assert (
        atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--executor", "dask", "--jobs", "2", "--quiet")[0]
        == 0
    )
    assert results(ws) == reference


@pytest.mark.slow
def test_dask_joins_a_running_scheduler(tmp_path, capsys, reference):
    distributed = pytest.importorskip("distributed")
    ws = simulated_workspace(tmp_path / "ws", capsys)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        code, out, _ = atcrf(
            capsys,
            "run",
            "--until",
            "frames",
            "--workspace",
            ws,
            "--executor",
            "dask",
            "--scheduler",
            cluster.scheduler_address,
            "--quiet",
        )
    assert (code, out.strip()) == (0, "12 steps: 12 ran, 0 cached, 0 failed")
    assert results(ws) == reference


@pytest.mark.slow
def test_forty_sessions_first_run_then_up_to_date(tmp_path, capsys):
    ws = simulated_workspace(
        tmp_path / "ws", capsys, "--subjects", "1,3,4,5", "--videos-per-activity", "1", "--no-depth"
    )
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--executor", "process", "--quiet")
    assert (code, out.strip()) == (0, "120 steps: 120 ran, 0 cached, 0 failed")
    code, out, _ = atcrf(capsys, "run", "--until", "frames", "--workspace", ws, "--quiet")
    assert out.strip() == "120 steps: 0 ran, 120 cached, 0 failed"
    code, out, _ = atcrf(capsys, "status", "--until", "frames", "--workspace", ws, "--explain")
    assert "everything is up to date" in out
