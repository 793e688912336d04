"""The detect_online step through the CLI on a tiny simulated corpus: Table 3's rows (task
'online_detection', both methods and targets) and the Kalman baselines' 'mhd_cm' per horizon land
in the catalog's metrics, and the trajectory_errors view holds the rows they average."""

from __future__ import annotations

from pathlib import Path

import pytest
from workspaces import simulated_workspace, sql

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    ws = tmp_path_factory.mktemp("online") / "ws"
    return simulated_workspace(ws, "1,3", "arranging_objects", seed=2, max_iterations=30, epsilon=1.0)


def test_table3_rows_and_trajectory_errors_in_the_catalog(workspace: Path, capsys) -> None:
    rows = sql(
        capsys,
        workspace,
        "select method, target, count(*) as n from metrics where task = 'online_detection' "
        "and metric = 'micro_pr' group by all order by method, target",
    )
    assert [(r["method"], r["target"]) for r in rows] == [
        ("atcrf_discrete", "affordance"),
        ("atcrf_discrete", "sub_activity"),
        ("full", "affordance"),
        ("full", "sub_activity"),
    ]
    mhd = sql(
        capsys,
        workspace,
        "select method, horizon_s, fold, value, n from metrics where metric = 'mhd_cm' order by all",
    )
    assert {(r["method"], r["horizon_s"]) for r in mhd} == {
        (m, h) for m in ("kalman", "kalman_target") for h in (1.0, 3.0, 10.0)
    }
    for r in mhd:
        (mean,) = sql(
            capsys,
            workspace,
            f"select avg(mhd_cm) as v, count(*) as n from trajectory_errors where method = '{r['method']}' "
            f"and horizon_s = {r['horizon_s']} and fold = '{r['fold']}'",
        )
        assert mean["n"] == r["n"] and abs(mean["v"] - r["value"]) < 1e-9
