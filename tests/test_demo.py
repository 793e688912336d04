"""pipeline.demo's lighter step parameters land in the demo workspace's atcrf.toml."""

from __future__ import annotations

from pathlib import Path

from pipeline import workspace
from pipeline.cli import main as atcrf
from pipeline.demo import DEMO_STEP_PARAMS, lighten
from pipeline.steps import PIPELINE


def test_lighten_writes_the_demo_parameters_and_keeps_the_others(tmp_path: Path) -> None:
    ws = tmp_path / "ws"
    assert atcrf(["init", "--workspace", str(ws), "--simulate", "--subjects", "1,3"]) == 0
    lighten(ws)
    steps = workspace.load(ws).step_params()
    defaults = {step.name: step.params for step in PIPELINE}
    assert steps["fit"]["epsilon"] == 1.0 != defaults["fit"]["epsilon"]
    assert steps["segment"]["prior_sessions"] == 3
    assert steps["segment"]["boundary_sessions"] == 0
    for step, values in steps.items():
        for key, value in values.items():
            if key not in DEMO_STEP_PARAMS.get(step, {}):
                assert value == defaults[step][key], (step, key)
    assert workspace.load(ws).simulated.params["subjects"] == [1, 3]
