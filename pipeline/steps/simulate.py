"""simulate: one simulated video -> its own small CAD-120 folder (per session).

Simulating per video (the simulator is deterministic per video) keeps chains independent: one
video's parameters or code changing reruns only that session's chain, and sessions simulate in
parallel. The session list comes from the configuration alone (subjects x activities x videos,
pipeline.sources.discover_simulated), so nothing has to run to know it. The step's parameters
are the simulated source's parameters (atcrf.toml [[source]] kind = "simulated"), less the three
that choose the set of videos.
"""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Step, StepContext
from pipeline.sources import simulate_step_params, simulation_config, simulation_defaults


def run(ctx: StepContext) -> dict[str, Any]:
    """Write the video's files, and the activity's label files holding just this video."""
    from stages.ingest.simulate import MARKER_NAME, simulate_video, write_video
    from stages.ingest.simulate.cad120_writer import marker_text

    subject, activity, index = ctx.session.locator
    cfg = simulation_config(
        {**ctx.params, "subjects": [subject], "activities": [activity], "videos_per_activity": index + 1}
    )
    written = write_video(ctx.out_dir, simulate_video(cfg, subject, activity, index), cfg)
    (written.annotation_dir / "activityLabel.txt").write_text(written.activity_label_line + "\n")
    (written.annotation_dir / "labeling.txt").write_text("".join(line + "\n" for line in written.labeling_lines))
    (ctx.out_dir / MARKER_NAME).write_text(marker_text(cfg))
    return {"subject": f"Subject{subject}", "activity": activity}


STEP = Step(
    name="simulate",
    version=4,  # 2: depth images from the layered renderer; 3: bites end at the mouth, repeat pours move;
    # 4: slower skeleton jitter (sensor.py)
    expand="session",
    func=run,
    params=simulate_step_params(simulation_defaults()),
    source_kinds=frozenset({"simulated"}),
    code=(
        "pipeline.steps.simulate",
        "stages.fileio",
        "stages.geometry",
        "stages.ingest.simulate",
        "stages.session",
    ),
    doc="one simulated video as a CAD-120 folder",
)
