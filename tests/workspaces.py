"""Running the command line inside tests, and small simulated workspaces for the pipeline tests."""

from __future__ import annotations

import json
from pathlib import Path

from pipeline.cli import main


def atcrf(capsys, *argv) -> tuple[int, str, str]:
    """`atcrf ARGV...` in-process: (exit code, stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def sql(capsys, ws: Path, query: str) -> list[dict]:
    """Rows of `atcrf sql --format json` as dicts."""
    code, out, err = atcrf(capsys, "sql", "--workspace", ws, query, "--format", "json")
    assert code == 0, err
    return json.loads(out)


def simulated_workspace(
    ws: Path,
    subjects: str,
    activities: str,
    seed: int = 0,
    max_iterations: int = 40,
    until: str | None = None,
    epsilon: float | None = None,
) -> Path:
    """A workspace over one simulated video (with depth) per subject and activity, run once.

    Fewer cutting-plane iterations than the default keep the structural SVM quick on a handful
    of training sessions; a looser `epsilon` (the fit step's tolerance) lets it converge quickly.
    """
    assert (
        main(
            [
                "init",
                str(ws),
                "--simulate",
                "--subjects",
                subjects,
                "--activities",
                activities,
                "--videos-per-activity",
                "1",
                "--seed",
                str(seed),
            ]
        )
        == 0
    )
    config = ws / "atcrf.toml"
    text = config.read_text().replace("max_iterations = 300", f"max_iterations = {max_iterations}")
    config.write_text(text if epsilon is None else text.replace("epsilon = 0.01", f"epsilon = {epsilon}"))
    assert main(["run", "--workspace", str(ws), "--quiet", *(["--until", until] if until else [])]) == 0
    return ws
