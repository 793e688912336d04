"""`python -m pipeline.demo DIR` (what `make demo` runs): a workspace over a small simulated
corpus, one run, the report, a Rerun recording of one session, then where they all are and a
query to try.

The corpus is small on purpose (4 subjects x 3 activities x 1 video, with depth images, and four
leave-one-subject-out folds of nine training videos each) and two steps are set lighter in the
demo's atcrf.toml (DEMO_STEP_PARAMS: a looser cutting-plane tolerance for `fit`, fewer prior
sessions for `segment`), so that the demo finishes in a few minutes and still fills every table
and figure of the report; `atcrf init --simulate` without options makes the full 120-video
benchmark corpus with the steps' defaults.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

DEMO_SUBJECTS = "1,3,4,5"
DEMO_ACTIVITIES = "making_cereal,taking_medicine,stacking_objects"
DEMO_VIDEOS = "1"
# Written into the demo workspace's atcrf.toml, over the steps' defaults (bench/RESULTS.md, "make
# demo"): fit's looser tolerance takes a fraction of the cutting-plane iterations at nearly the same
# Table 1 accuracy, and its inner cross-validation has one grid point (the value the benchmark's
# folds choose), so it only cross-fits the activity classifier; segment chooses its prior,
# temperature and vote weights on 3 training sessions instead of all 9 of a demo fold; anticipation
# points come every 2 s instead of every half second, and the particle methods draw 20 particles
# and keep 10 chains instead of 40 and 20 (anticipate and detect_online were most of the demo's
# time).
DEMO_PARTICLES = {"every_s": 2.0, "n_particles": 20, "keep_particles": 10}
DEMO_STEP_PARAMS = {
    "fit": {"epsilon": 1.0, "C_grid": [1.0], "losses": ["hamming"]},
    "segment": {"prior_sessions": 3, "boundary_sessions": 0},
    "anticipate": DEMO_PARTICLES,
    "detect_online": DEMO_PARTICLES,
}
QUERY = (
    "select subject, round(value, 3) as sub_activity_accuracy from metrics where method = 'full' "
    "and target = 'sub_activity' and metric = 'micro_pr' and segmentation = 'ground_truth' order by subject"
)


def main(argv: list[str] | None = None) -> int:
    from pipeline.cli import main as atcrf
    from pipeline.workspace import CONFIG_FILE

    parser = argparse.ArgumentParser(prog="python -m pipeline.demo", description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, help="the demo workspace (created, or reused if it exists)")
    args = parser.parse_args(argv)
    ws = args.dir.resolve()
    if not (ws / CONFIG_FILE).is_file():
        code = atcrf(
            [
                "init",
                "--workspace",
                str(ws),
                "--simulate",
                "--subjects",
                DEMO_SUBJECTS,
                "--activities",
                DEMO_ACTIVITIES,
                "--videos-per-activity",
                DEMO_VIDEOS,
            ]
        )
        if code:
            return code
        lighten(ws)
    code = atcrf(["run", "--workspace", str(ws), "--executor", "process"])
    if code:
        print(
            f"\nthe demo run failed (exit {code}); `atcrf sql --workspace {ws} 'select * from failed_steps'` says why"
        )
        return code
    code = atcrf(["report", "--workspace", str(ws)])
    if code:
        return code
    replayed = first_session(ws)
    rrd = ws / "replay" / f"{replayed}.rrd"
    code = atcrf(["replay", replayed, "--workspace", str(ws), "--out", str(rrd)])
    print(f"\nworkspace:  {ws}  (atcrf.toml: sources and step parameters)")
    print(f"results:    {ws / 'results'}  (mcap/ session MCAPs; frames/, object_frames/, features/ Parquet by subject;")
    print("            predictions/ and metrics/ Parquet per fold)")
    print(
        f"catalog:    {ws / 'catalog.duckdb'}  "
        "(sessions, frames, object_frames, predictions, metrics, metrics_summary, runs, steps)"
    )
    print(f"report:     {ws / 'reports' / 'report.md'}  (Table 1, confusion matrices, per-session timelines)")
    print(f"annotated:  {ws / 'results' / 'annotated'}  (annotated MCAPs, one per session)")
    print(f"replay:     {rrd}  (open with `rerun {rrd}`; `atcrf replay SESSION_ID --workspace ...` for others)")
    print("the data is SIMULATED (stages.ingest.simulate), not CAD-120")
    exe = shlex.quote(
        str(Path(sys.executable).parent / "atcrf")
    )  # the venv's command, wherever the shell's PATH points
    print("\ntry:")
    print(f"  {exe} sql --workspace {shlex.quote(str(ws))} {shlex.quote(QUERY)}")
    print(f"  {exe} status --workspace {shlex.quote(str(ws))} --explain")
    return code


def lighten(ws: Path) -> None:
    """Write DEMO_STEP_PARAMS into the new workspace's atcrf.toml (a reused one keeps its own)."""
    from pipeline import workspace

    loaded = workspace.load(ws)
    for step, values in DEMO_STEP_PARAMS.items():
        loaded.steps.setdefault(step, {}).update(values)
    loaded.check_step_params()
    loaded.save()


def first_session(ws: Path) -> str:
    """The id of the workspace's first session (in id order), the one the demo replays."""
    from pipeline import workspace
    from pipeline.sources import discover_sessions

    return min(s.session_id for s in discover_sessions(workspace.load(ws).sources))


if __name__ == "__main__":
    sys.exit(main())
