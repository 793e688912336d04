"""Every executor runs a task with its BLAS and OpenMP pools pinned to one thread, so a long
floating-point reduction gives the same bits whatever the executor or the process's threads."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_engine_core import Toy
from threadpoolctl import threadpool_info, threadpool_limits

from pipeline.engine.step import SOURCE, Input, Step


def pools() -> dict[str, int]:
    """Each loaded BLAS / OpenMP library -> its threads."""
    return {f"{p['internal_api']} {p['filepath']}": p["num_threads"] for p in threadpool_info()}


def long_dot() -> float:
    """A dot product long enough for a multi-threaded OpenBLAS to split it into partial sums."""
    rng = np.random.default_rng(7)
    return float(rng.standard_normal(1_000_000) @ rng.standard_normal(1_000_000))


def report_threads(ctx):
    import scipy.linalg  # noqa: F401 - loads scipy's own OpenBLAS, inside the task in a fresh worker

    ctx.output("threads.json").write_text(json.dumps({"pools": pools(), "dot": long_dot().hex()}))


STEPS = [Step("threads", 1, "session", report_threads, inputs=(Input("src", SOURCE),), outputs=("threads.json",))]


def reports(toy: Toy, summary) -> list[dict]:
    return [json.loads((entry.path / "threads.json").read_text()) for entry in summary.entries.values()]


@pytest.mark.parametrize("executor", ["serial", "process"])
def test_a_task_runs_one_blas_thread_and_the_process_gets_its_threads_back(tmp_path, executor):
    with threadpool_limits(limits=2):
        before = pools()
        if set(before.values()) != {2}:
            pytest.skip("needs BLAS pools of two threads (two cores)")
        with threadpool_limits(limits=1):
            single = long_dot().hex()
        statuses, summary = Toy(tmp_path).run(steps=STEPS, executor=executor, jobs=2)
        assert set(statuses.values()) == {"ran"}
        # restored after the task (serial: in this very process); one loaded by it keeps one thread
        assert {name: n for name, n in pools().items() if name in before} == before
    found = reports(Toy(tmp_path), summary)
    assert len(found) == 3
    for doc in found:
        assert any("libscipy_openblas-" in name for name in doc["pools"])  # loaded during the task
        assert set(doc["pools"].values()) == {1}, doc["pools"]
        assert doc["dot"] == single
