"""fit: one fold's detection model from its training sessions' features (never its test sessions,
never an unlabelled session: it has no ground truth to learn from)."""

from __future__ import annotations

from typing import Any

from pipeline.engine.step import Input, Step, StepContext
from pipeline.steps import code


def run(ctx: StepContext) -> dict[str, Any]:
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
    return {
        "training_sessions": len(train),
        **{f"{name}_iterations": r.iterations for name, r in results.items()},
        **{f"{name}_converged": r.converged for name, r in results.items()},
        **{f"{name}_seconds": round(r.seconds, 3) for name, r in results.items()},
    }


def model_files() -> tuple[str, ...]:
    from stages.detection.model import MODEL_FILES

    return MODEL_FILES


STEP = Step(
    name="fit",
    version=1,
    expand="fold",
    func=run,
    params={"C": 0.1, "epsilon": 0.01, "loss": "hamming", "max_iterations": 300},
    inputs=(Input("train", "features", sessions="train"),),
    outputs=model_files(),
    code=("pipeline.steps.fit", *code.MODEL, *code.FEATURES, "stages.detection.store"),
    doc="bin thresholds, CRF weights (full, additive), activity classifier of one fold",
)
