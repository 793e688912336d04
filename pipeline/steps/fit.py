"""fit: one fold's detection model and anticipation model from its training sessions' features
(never its test sessions, never an unlabelled session: it has no ground truth to learn from).
The SSVM's C and loss are chosen over `C_grid` x `losses` by leave-one-subject-out inside the
training subjects (inner fits at `inner_epsilon`, at most `inner_max_iterations` cutting-plane
iterations per grid point, warm-started along C); the chosen values and every inner score are
written to hyperparameters.parquet (the catalog's `hyperparameters` table) and the facts. The
anticipation model (stages.anticipation.models) bins its exemplars with the detection model's
thresholds and is saved beside it, in the same folder. Its temperature is chosen on the labelled
ones of `anticipation_tuning_sessions` training sessions (evenly spaced in session-id order;
stages.anticipation.tuning) unless `anticipation_temperature` gives one. The motion model
(stages.anticipation.motion: affordance potentials and trajectories) is fitted on the labelled
training sessions' frames and ground truth and saved in the same folder. The particle methods'
temperature is chosen with it on the labelled ones of `anticipation_particle_tuning_sessions`
training sessions (fewer: each point runs the particles once per grid value) unless
`anticipation_particle_temperature` gives one."""

from __future__ import annotations

import time
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from pipeline.engine.step import Input, Step, StepContext
from pipeline.steps import code
from pipeline.steps.frames import NOMINAL_RATE_HZ
from schemas.files import SESSION_MCAP

if TYPE_CHECKING:
    from stages.anticipation.models import AnticipationModel
    from stages.anticipation.motion import MotionModel
    from stages.detection.model import DetectionModel
    from stages.session import Session

HYPERPARAMETERS_FILE = "hyperparameters.parquet"


def run(ctx: StepContext) -> dict[str, Any]:
    from stages.anticipation.models import fit_anticipation_model
    from stages.anticipation.motion import fit_motion_model
    from stages.detection.model import fit_detection_model
    from stages.detection.store import has_ground_truth, is_labelled, load_session_features
    from stages.errors import MissingInputError

    train = [load_session_features(path) for _, path in sorted(ctx.inputs["train"].items()) if is_labelled(path)]
    if not train:
        raise MissingInputError(
            f"fold {ctx.target} has no labelled training session: nothing to fit the detection model on"
        )
    model, results, selection = fit_detection_model(
        train,
        C_grid=tuple(float(c) for c in ctx.params["C_grid"]),
        losses=tuple(ctx.params["losses"]),
        epsilon=ctx.params["epsilon"],
        max_iterations=ctx.params["max_iterations"],
        inner_epsilon=ctx.params["inner_epsilon"],
        inner_max_iterations=ctx.params["inner_max_iterations"],
    )
    model.save(ctx.out_dir)
    write_hyperparameters(ctx.output(HYPERPARAMETERS_FILE), ctx.target, model, selection)
    anticipation = fit_anticipation_model(
        train,
        model.thresholds,
        rate_hz=ctx.params["rate_hz"],
        smoothing=ctx.params["anticipation_smoothing"],
        contact_m=ctx.params["anticipation_contact_m"],
    )
    sessions = training_sessions(ctx)
    motion = fit_motion_model(
        [s for _, s in sessions if has_ground_truth(s)], contact_m=ctx.params["anticipation_contact_m"]
    )
    motion.save(ctx.out_dir)
    anticipation, tuning = tuned(anticipation, model, motion, sessions, ctx)
    anticipation.save(ctx.out_dir)
    return {
        "training_sessions": len(train),
        "motion_training_sessions": len(motion.training_sessions),
        "motion_trajectories": int(motion.trajectories.counts.sum()),
        "motion_affordance_examples": int(motion.potentials.samples.sum()),
        **tuning,
        "C": model.C,
        "loss": model.loss,
        "selected_by": "inner_cv" if selection is not None else "first_grid_point",
        **{f"{name}_iterations": r.iterations for name, r in results.items()},
        **{f"{name}_converged": r.converged for name, r in results.items()},
        **{f"{name}_seconds": round(r.seconds, 3) for name, r in results.items()},
    }


def training_sessions(ctx: StepContext) -> list[tuple[str, Session]]:
    """The fold's training sessions (id, session at the nominal rate), in id order."""
    from stages.resample import resample_session
    from stages.session_mcap import read_session_mcap

    return [
        (sid, resample_session(read_session_mcap(path / SESSION_MCAP), ctx.params["rate_hz"]))
        for sid, path in sorted(ctx.inputs["train_sessions"].items())
    ]


def tuned(
    anticipation: AnticipationModel,
    detection: DetectionModel,
    motion: MotionModel,
    sessions: list[tuple[str, Session]],
    ctx: StepContext,
) -> tuple[AnticipationModel, dict]:
    """The anticipation model with its two temperatures given or chosen on the labelled ones of
    `anticipation_tuning_sessions` (ATCRF-discrete's) and `anticipation_particle_tuning_sessions`
    (the particles', with the fold's `motion` model) training `sessions`, and the facts of the choices."""
    from stages.anticipation.tuning import choose_particle_temperature, choose_temperature

    facts: dict[str, Any] = {}
    for name, field, count, choose in (
        ("anticipation_temperature", "temperature", "anticipation_tuning_sessions", choose_temperature),
        (
            "anticipation_particle_temperature",
            "particle_temperature",
            "anticipation_particle_tuning_sessions",
            lambda labelled, detection, model: choose_particle_temperature(labelled, detection, model, motion),
        ),
    ):
        given = ctx.params[name]
        if given != "auto":
            anticipation = replace(anticipation, **{field: float(given)})
            facts[name] = float(given)
            continue
        labelled = labelled_subset(sessions, ctx.params[count])
        started = time.process_time()
        choice = choose(labelled, detection, anticipation)
        anticipation = replace(anticipation, **{field: choice.temperature})
        facts |= {
            name: choice.temperature,
            f"{name}_scores": dict(zip([str(t) for t in choice.grid], choice.scores)),
            f"{name}_sessions": len(labelled),
            f"{name}_points": choice.points,
            f"{name}_cpu_seconds": round(time.process_time() - started, 3),
        }
    return anticipation, facts


def labelled_subset(sessions: list[tuple[str, Session]], count: int) -> list[Session]:
    """The labelled ones of `count` evenly spaced `sessions` (session-id order)."""
    from stages.detection.store import has_ground_truth
    from stages.subsets import evenly_spaced

    return [s for _, s in evenly_spaced(sessions, count) if has_ground_truth(s)]


def write_hyperparameters(path, fold: str, model, selection) -> None:
    """One row per (inner fold, grid point) with its scores, then one row per chosen value."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from schemas.detection_tables import HYPERPARAMETERS_SCHEMA

    columns: dict[str, list] = {f.name: [] for f in HYPERPARAMETERS_SCHEMA}
    chosen = (model.C, model.loss)
    for score in selection.scores if selection is not None else ():
        for name, value in zip(
            columns,
            (
                fold,
                score.held_out,
                score.C,
                score.loss,
                score.sub_activity_micro,
                score.affordance_micro,
                score.criterion,
                score.iterations,
                score.converged,
                (score.C, score.loss) == chosen,
            ),
        ):
            columns[name].append(value)
    for name, value in zip(columns, (fold, None, model.C, model.loss, None, None, None, None, None, True)):
        columns[name].append(value)
    pq.write_table(pa.table(columns, schema=HYPERPARAMETERS_SCHEMA), path, compression="zstd")


def model_files() -> tuple[str, ...]:
    from stages.anticipation.models import ANTICIPATION_MODEL_FILES
    from stages.anticipation.motion import MOTION_MODEL_FILES
    from stages.detection.model import MODEL_FILES

    return (*MODEL_FILES, *ANTICIPATION_MODEL_FILES, *MOTION_MODEL_FILES, HYPERPARAMETERS_FILE)


def anticipation_params() -> dict[str, float | int | str]:
    from stages.anticipation.models import DEFAULT_CONTACT_M, DEFAULT_SMOOTHING

    return {
        "anticipation_smoothing": DEFAULT_SMOOTHING,
        "anticipation_contact_m": DEFAULT_CONTACT_M,
        "anticipation_temperature": "auto",  # or a positive number
        "anticipation_tuning_sessions": 12,
        "anticipation_particle_temperature": "auto",  # or a positive number
        "anticipation_particle_tuning_sessions": 3,
    }


STEP = Step(
    name="fit",
    version=10,  # 3: the temperature chosen on the fold; 4: features by hand role, additive temporal edges;
    # 5: C and loss by inner cross-validation; 6: the temperature chosen over futures from the current
    # segment's likely labels, one median length per segment; 7: the motion model (affordance
    # potentials, trajectories), BLAS pinned to one thread (the same weights on every executor);
    # 8: the activity descriptor adds affordances per sub-activity and the moved objects' rise;
    # 9: each candidate temperature scored with the current segment's label probabilities at that
    # temperature, the particle methods' own temperature chosen on the fold; 10: the particles' future
    # frames laid out anew (one block for the particles where nothing moves; the particle temperature's
    # scores move in their last digits)
    expand="fold",
    func=run,
    params={
        "C_grid": [0.1, 1.0],
        "losses": ["segment_normalised", "hamming"],
        "epsilon": 0.01,
        "max_iterations": 300,
        "inner_epsilon": 0.05,
        "inner_max_iterations": 20,
        "rate_hz": NOMINAL_RATE_HZ,
        **anticipation_params(),
    },
    inputs=(Input("train", "features", sessions="train"), Input("train_sessions", "convert", sessions="train")),
    outputs=model_files(),
    publish={HYPERPARAMETERS_FILE: "hyperparameters/{target}.parquet"},
    code=(
        "pipeline.steps.fit",
        *code.MODEL,
        *code.FEATURES,
        *code.SESSION_IO,
        *code.ANTICIPATION,
        "stages.detection.store",
        "stages.subsets",
    ),
    doc="C and loss by inner CV; bin thresholds, CRF weights, activity classifiers, anticipation model of one fold",
)
