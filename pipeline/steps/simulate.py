"""simulate: one simulated video -> its own small CAD-120 folder (per session).

Simulating per video (the simulator is deterministic per video) keeps chains independent: one
video's parameters or code changing reruns only that session's chain, and sessions simulate in
parallel. The session list comes from the configuration alone (subjects x activities x videos),
so nothing has to run to know it. The step's parameters are the simulated source's parameters
(atcrf.toml [[source]] kind = "simulated"), less the three that choose the set of videos.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from pipeline.engine.step import SessionRef, Step, StepContext
from stages.ingest.simulate.config import SimulationConfig

# Which videos exist, not what a video looks like: kept out of each video's key.
CORPUS_FIELDS = ("subjects", "activities", "videos_per_activity")
SHOWN_IN_TOML = (*CORPUS_FIELDS, "seed", "depth")


def defaults() -> dict[str, Any]:
    config = SimulationConfig()
    return {f.name: getattr(config, f.name) for f in fields(SimulationConfig)}


def simulation_source(chosen: dict[str, Any]):
    """The [[source]] table of a simulated corpus: its main parameters spelled out."""
    from pipeline.workspace import SourceSpec

    params = {name: defaults()[name] for name in SHOWN_IN_TOML} | chosen
    config(params)  # refuse bad values now rather than at the first run
    return SourceSpec("simulated", None, {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()})


def config(params: dict[str, Any]) -> SimulationConfig:
    from stages.errors import UsageError

    unknown = sorted(set(params) - set(defaults()))
    if unknown:
        raise UsageError(
            f"simulated source: unknown parameter {', '.join(unknown)} (expected some of {', '.join(defaults())})"
        )
    try:
        return SimulationConfig(**params)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"simulated source: {exc}") from None


def step_params_of_source(params: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in params.items() if k not in CORPUS_FIELDS}


def simulated_sessions(params: dict[str, Any]) -> list[SessionRef]:
    from stages.ingest.simulate.video import video_id_for

    cfg = config(params)
    return [
        SessionRef(
            session_id=video_id_for(cfg.seed, subject, activity, index),
            kind="simulated",
            subject=f"Subject{subject}",
            activity=activity,
            producer="simulate",
            locator=(subject, activity, index),
        )
        for subject in cfg.subjects
        for activity in cfg.activities
        for index in range(cfg.videos_per_activity)
    ]


def run(ctx: StepContext) -> dict[str, Any]:
    """Write the video's files, and the activity's label files holding just this video."""
    from stages.ingest.simulate import MARKER_NAME, simulate_video, write_video
    from stages.ingest.simulate.cad120_writer import marker_text

    subject, activity, index = ctx.session.locator
    cfg = config({**ctx.params, "subjects": [subject], "activities": [activity], "videos_per_activity": index + 1})
    written = write_video(ctx.out_dir, simulate_video(cfg, subject, activity, index), cfg)
    (written.annotation_dir / "activityLabel.txt").write_text(written.activity_label_line + "\n")
    (written.annotation_dir / "labeling.txt").write_text("".join(line + "\n" for line in written.labeling_lines))
    (ctx.out_dir / MARKER_NAME).write_text(marker_text(cfg))
    return {"subject": f"Subject{subject}", "activity": activity}


STEP = Step(
    name="simulate",
    version=1,
    expand="session",
    func=run,
    params={k: v for k, v in defaults().items() if k not in CORPUS_FIELDS},
    source_kinds=frozenset({"simulated"}),
    code=("pipeline.steps.simulate", "stages.ingest.simulate"),
    doc="one simulated video as a CAD-120 folder",
)
