"""The whole pipeline over a small simulated workspace gives the same bytes on every executor:
serial, a process pool, a Dask LocalCluster, and a real Dask cluster (`dask scheduler` and two
`dask worker` processes, as a cluster user starts them) one of whose workers is killed mid-run."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.cli import main
from pipeline.demo import lighten

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]

REPO = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).parent / "dask"
CORPUS = ["--subjects", "1,3,4", "--activities", "making_cereal,taking_medicine", "--videos-per-activity", "1"]
STEPS = 51  # 6 sessions x 8 per-session steps, 3 folds x (fit, label, evaluate, ...) per fold


def workspace(path: Path) -> Path:
    """Three subjects, two activities, one video each, with the demo's lighter step parameters."""
    assert main(["init", "--workspace", str(path), "--simulate", *CORPUS]) == 0
    lighten(path)
    return path


def outputs(ws: Path) -> dict[str, bytes]:
    """Every result table and every cache entry's files (model .npy / .json, tables, MCAPs), by
    path: the keys are in the paths, so equal paths also mean equal cache keys. Manifests hold
    timings and hosts, and are left out."""
    tables = {p.relative_to(ws).as_posix(): p.read_bytes() for p in sorted((ws / "results").rglob("*.parquet"))}
    cache = ws / ".atcrf" / "cache"
    entries = {
        p.relative_to(ws).as_posix(): p.read_bytes()
        for p in sorted(cache.glob("*/*/**/*"))
        if p.is_file() and p.name != "manifest.json" and not p.relative_to(cache).parts[1].startswith(".")
    }
    return tables | entries


def assert_same(found: dict[str, bytes], expected: dict[str, bytes]) -> None:
    assert sorted(found) == sorted(expected)
    assert [name for name in expected if found[name] != expected[name]] == []


@pytest.fixture(scope="module")
def serial(tmp_path_factory) -> dict[str, bytes]:
    ws = workspace(tmp_path_factory.mktemp("serial") / "ws")
    assert main(["run", "--workspace", str(ws), "--quiet"]) == 0
    found = outputs(ws)
    assert any(name.endswith("weights_full.npy") for name in found)
    assert any(name.startswith("results/metrics/") for name in found)
    return found


@pytest.mark.parametrize(
    "options",
    [["--executor", "process", "--jobs", "2"], ["--executor", "dask", "--jobs", "2"]],
    ids=["process", "dask"],
)
def test_every_executor_gives_the_serial_bytes(tmp_path, serial, options):
    if "dask" in options:
        pytest.importorskip("distributed")
    ws = workspace(tmp_path / "ws")
    assert main(["run", "--workspace", str(ws), "--quiet", *options]) == 0
    assert_same(outputs(ws), serial)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(log: Path, *argv) -> subprocess.Popen:
    """A process in its own group (killing the group takes a worker's nanny and its child) that
    logs into `log` and imports this checkout's code, as a cluster's workers import atcrf."""
    path = os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p)
    with log.open("w") as out:
        return subprocess.Popen(
            [*map(str, argv)],
            cwd=REPO,
            env={**os.environ, "PYTHONPATH": path},
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


def committed(ws: Path) -> int:
    return sum(1 for p in (ws / ".atcrf" / "cache").glob("*/*/manifest.json") if not p.parent.name.startswith("."))


def test_a_cluster_that_loses_a_worker_mid_run_gives_the_serial_bytes(tmp_path, serial):
    distributed = pytest.importorskip("distributed")
    ws = workspace(tmp_path / "ws")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    cluster = [
        start(tmp_path / "scheduler.log", DASK, "scheduler", "--host", "127.0.0.1", "--port", port, "--no-dashboard")
    ]
    try:
        cluster += [
            start(tmp_path / f"worker{i}.log", DASK, "worker", address, "--nthreads", "1", "--no-dashboard")
            for i in range(2)
        ]
        with distributed.Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        log = tmp_path / "run.log"
        run = start(
            log,
            sys.executable,
            "-m",
            "pipeline.cli",
            "run",
            "--workspace",
            ws,
            "--executor",
            "dask",
            "--scheduler",
            address,
            "--quiet",
        )
        deadline = time.monotonic() + 600
        while committed(ws) < STEPS // 3 and run.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert run.poll() is None, log.read_text()  # still running: the kill lands mid-run
        os.killpg(cluster[1].pid, signal.SIGKILL)
        cluster[1].wait()
        assert run.wait(timeout=600) == 0, log.read_text()
        out = log.read_text()
        assert f"{STEPS} steps: {STEPS} ran, 0 cached, 0 failed" in out
    finally:
        for proc in cluster:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    assert_same(outputs(ws), serial)
