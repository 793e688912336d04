"""fit: one fold's detection model and anticipation model from its training sessions' features
(never its test sessions, never an unlabelled session: it has no ground truth to learn from).
The anticipation model (stages.anticipation.models) bins its exemplars with the detection
model's thresholds and is saved beside it, in the same folder."""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext
from pipeline.steps import code
from pipeline.steps.frames import NOMINAL_RATE_HZ


def run(ctx: StepContext) -> dict[str, Any]:
    from stages.anticipation.models import fit_anticipation_model
    from stages.detection.model import fit_detection_model
    from stages.detection.store import is_labelled, load_session_features
    from stages.errors import MissingInputError

    train = [load_session_features(path) for _, path in sorted(ctx.inputs["train"].items()) if is_labelled(path)]
    if not train:
        raise MissingInputError(
            f"fold {ctx.target} has no labelled training session: nothing to fit the detection model on"
        )
    model, results = fit_detection_model(
        train,
        C=ctx.params["C"],
        epsilon=ctx.params["epsilon"],
        loss=ctx.params["loss"],
        max_iterations=ctx.params["max_iterations"],
    )
    model.save(ctx.out_dir)
    fit_anticipation_model(
        train,
        model.thresholds,
        rate_hz=ctx.params["rate_hz"],
        smoothing=ctx.params["anticipation_smoothing"],
        contact_m=ctx.params["anticipation_contact_m"],
        temperature=ctx.params["anticipation_temperature"],
    ).save(ctx.out_dir)
    return {
        "training_sessions": len(train),
        **{f"{name}_iterations": r.iterations for name, r in results.items()},
        **{f"{name}_converged": r.converged for name, r in results.items()},
        **{f"{name}_seconds": round(r.seconds, 3) for name, r in results.items()},
    }


def model_files() -> tuple[str, ...]:
    from stages.anticipation.models import ANTICIPATION_MODEL_FILES
    from stages.detection.model import MODEL_FILES

    return MODEL_FILES + ANTICIPATION_MODEL_FILES


def anticipation_params() -> dict[str, float]:
    from stages.anticipation.models import DEFAULT_CONTACT_M, DEFAULT_SMOOTHING, DEFAULT_TEMPERATURE

    return {
        "anticipation_smoothing": DEFAULT_SMOOTHING,
        "anticipation_contact_m": DEFAULT_CONTACT_M,
        "anticipation_temperature": DEFAULT_TEMPERATURE,
    }


STEP = Step(
    name="fit",
    version=3,
    expand="fold",
    func=run,
    params={
        "C": 0.1,
        "epsilon": 0.01,
        "loss": "hamming",
        "max_iterations": 300,
        "rate_hz": NOMINAL_RATE_HZ,
        **anticipation_params(),
    },
    inputs=(Input("train", "features", sessions="train"),),
    outputs=model_files(),
    code=("pipeline.steps.fit", *code.MODEL, *code.FEATURES, "stages.detection.store", "stages.anticipation.models"),
    doc="bin thresholds, CRF weights (full, additive), activity classifier, anticipation model of one fold",
)
