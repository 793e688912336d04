"""The pipeline's steps, in the order a reader meets them.

Adding a step: write pipeline/steps/<name>.py declaring `STEP = Step(...)` (a thin wrapper that
calls a stages function), add it to PIPELINE below, and bump its version whenever its code
changes what it writes. Expansion, caching, scheduling, the ledger and `status --explain` then
apply to it with nothing else to change.
"""

from __future__ import annotations

from pipeline.engine.step import SessionRef, Step
from pipeline.steps import (
    annotate,
    anticipate,
    convert,
    detect_online,
    evaluate,
    evaluate_anticipation,
    evaluate_response,
    evaluate_segmentation,
    features,
    fit,
    frames,
    label,
    respond,
    segment,
    simulate,
)

PIPELINE: tuple[Step, ...] = (
    simulate.STEP,
    convert.STEP,
    frames.STEP,
    features.STEP,
    fit.STEP,
    label.STEP,
    evaluate.STEP,
    segment.STEP,
    evaluate_segmentation.STEP,
    anticipate.STEP,
    evaluate_anticipation.STEP,
    detect_online.STEP,
    respond.STEP,
    evaluate_response.STEP,
    annotate.STEP,
)


def check_sources(sessions: list[SessionRef]) -> None:
    """Every discovered session must have a converter; say so before anything runs."""
    from stages.errors import UsageError

    unhandled = sorted({s.kind for s in sessions if not convert.STEP.applies_to(s)})
    if unhandled:
        raise UsageError(
            f"no converter for {', '.join(unhandled)} sources yet (converters: {', '.join(sorted(convert.CONVERTERS))})"
        )
