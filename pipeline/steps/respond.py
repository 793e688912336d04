"""respond: a robot log's instructions decided by every response policy (paper section 8.4;
stages.response), with the model of the fold that tests the session.

Which model: a robot log (a `rosbag:` source) is an evaluation-only session of the robot's
subject, tested in fold-robot by the model of every training subject. A session whose subject
discovery does not know (an `mcap:` source, e.g. a converted robot log: discovery does not open
the file) was never in any fold's training set either, so any fold's model would be fair; the
model of every training subject is the better one (it saw the most people), and it is what a
session of unknown subject is tested with, in fold-unknown (pipeline.engine.graph.
leave_one_subject_out). Both folds train on the same sessions; the decisions' `fold` names the one
used.

Reads the converted session (a robot log, or a session MCAP source) with its instructions
(`/instructions`, carried over by the conversion) at the model's nominal rate, and the fold's
detection and anticipation models.
Each decision sees the session up to the instruction's stamp only. Writes one row per
instruction and policy (schemas.response_tables), its truth from the session's ground truth
(none known: truth false).
"""

from __future__ import annotations

from typing import Any

from pipeline.engine.graph import fold_name
from pipeline.engine.step import Input, Step, StepContext
from pipeline.steps import code
from pipeline.steps.frames import NOMINAL_RATE_HZ
from schemas.files import DECISIONS_FILE, SESSION_MCAP


def run(ctx: StepContext) -> dict[str, Any]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from schemas.response_tables import DECISIONS_SCHEMA
    from stages.anticipation.models import AnticipationModel
    from stages.anticipation.motion import MotionModel
    from stages.anticipation.truth import frame_truth
    from stages.detection.model import DetectionModel
    from stages.resample import resample_session
    from stages.response.policies import ALWAYS_POUR, PolicyConfig, decide
    from stages.session_mcap import read_session_mcap

    p = ctx.params
    config = PolicyConfig(
        window_s=p["window_s"],
        cup_affordances=tuple(p["cup_affordances"]),
        door_affordances=tuple(p["door_affordances"]),
        top_k=p["top_k"],
        segmentation=p["segmentation"],
        n_hypotheses=p["n_hypotheses"],
        seed=p["seed"],
        rate_hz=p["rate_hz"],
        approach_s=p["approach_s"],
        approach_m=p["approach_m"],
        door_horizon_s=p["door_horizon_s"],
    )
    session = resample_session(read_session_mcap(ctx.inputs["session"] / SESSION_MCAP), config.rate_hz)
    detection = DetectionModel.load(ctx.inputs["model"])
    model = AnticipationModel.load(ctx.inputs["model"])
    motion = MotionModel.load(ctx.inputs["model"])
    _, truth_aff = frame_truth(session.ground_truth, session.frames, session.n_objects)
    instructions = session.instructions
    fold = fold_name(ctx.session.subject if ctx.session is not None else None)
    decisions = [
        decide(session, instruction, policy, detection, model, config, truth_aff, motion)
        for instruction in instructions
        for policy in p["policies"]
        if not (policy == ALWAYS_POUR and instruction.kind != "pour")
    ]
    columns: dict[str, list] = {name: [] for name in DECISIONS_SCHEMA.names}
    for d in decisions:
        row = {
            "session_id": d.session_id,
            "subject": session.info.subject,
            "fold": fold,
            "instruction_stamp_ns": d.stamp_ns,
            "kind": d.kind,
            "policy": d.policy,
            "decision": d.decision,
            "object_id": d.object_id,
            "observed_until_frame": d.observed_until,
            "window_s": d.window_s,
            "anticipations": list(d.anticipations),
            "truth": d.truth,
            "first_use_frame": d.first_use,
            "lead_s": d.lead_s(config.rate_hz),
            "correct": d.correct,
        }
        for name, value in row.items():
            columns[name].append(value)
    pq.write_table(pa.table(columns, schema=DECISIONS_SCHEMA), ctx.output(DECISIONS_FILE), compression="zstd")
    return {"instructions": len(instructions), "decisions": len(decisions)}


STEP = Step(
    name="respond",
    version=4,  # 3: decisions name the fold actually used (fold-unknown for a session of unknown subject);
    # 4: 'full' re-segments a bounded lookback of the past, particles' future frames laid out anew
    expand="session",
    func=run,
    params={
        "policies": ["full", "atcrf_discrete", "markov", "always_pour"],
        "window_s": 3.0,
        "cup_affordances": ["reachable", "movable", "drinkable", "pourto"],
        "door_affordances": ["reachable", "openable"],
        "top_k": 3,
        "segmentation": "heuristic",
        "n_hypotheses": 10,
        "seed": 0,
        "rate_hz": NOMINAL_RATE_HZ,
        "approach_s": 1.0,
        "approach_m": 0.05,
        "door_horizon_s": 10.0,
    },
    inputs=(Input("session", "convert"), Input("model", "fit", sessions="fold")),
    outputs=(DECISIONS_FILE,),
    source_kinds=frozenset({"rosbag", "mcap"}),
    publish={DECISIONS_FILE: "decisions/{session_id}.parquet"},
    code=(
        "pipeline.steps.respond",
        *code.MODEL,
        *code.FEATURES,
        *code.SESSION_IO,
        *code.ANTICIPATION,
        "stages.ingest.openni_tf",  # robot_scenarios' (the door's affordances) imports
        "stages.ingest.robot_bag_writer",
        "stages.ingest.robot_scenarios",
        "stages.ingest.ros_types",
        "stages.ingest.rosbag_profile",
        "stages.response",
    ),
    doc="each instruction of a robot log decided by every response policy, from the past only",
)
