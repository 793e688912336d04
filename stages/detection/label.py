"""Label one session with every detection method of Table 1, and turn the result into rows.

Methods: 'full' and 'additive' (the CRF's exact MAP labeling with the fold's weights), 'max_class'
and 'chance' (stages.baselines). The high-level activity of the CRF methods (target 'activity')
comes from the fold's activity classifier trained on cross-fitted predicted labelings, applied to
that method's own labeling; target 'activity_truth_trained' holds what the classifier trained on
ground-truth labelings says of the same labeling, for comparison (stages.detection.model).
max_class takes the most frequent training activity, chance draws one uniformly.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from schemas.detection_tables import PREDICTIONS_SCHEMA
from schemas.vocab import ACTIVITIES, AFFORDANCES, SUB_ACTIVITIES
from stages.activity.classifier import session_descriptor
from stages.baselines.simple import chance_labels, max_class_labels
from stages.crf.graph import Labels, allowed_from_types, type_affordance_mask
from stages.crf.inference import predict
from stages.detection.examples import SessionFeatures, labeling_of, session_graph
from stages.detection.model import DetectionModel
from stages.session import Labeling

METHODS = ("chance", "max_class", "full", "additive")


@dataclass(frozen=True)
class MethodResult:
    labeling: Labeling  # segments with sub-activity and affordances; .activity = detected activity
    energy: float  # the CRF energy of the labeling (NaN for baselines)
    backend: str  # which inference backend ran ("" for baselines)
    activity_truth_trained: str = ""  # the ground-truth-trained classifier's activity (CRF methods only)


def session_seed(session_id: str, salt: str) -> int:
    """A stable seed per session (Python's hash() is salted per process)."""
    return int.from_bytes(hashlib.sha256(f"{salt}:{session_id}".encode()).digest()[:8], "little")


def label_session(
    model: DetectionModel, session: SessionFeatures, segmentation: str, seed: int = 0
) -> dict[str, MethodResult]:
    f = session.features
    s, k = f.n_segments, f.n_objects
    type_mask = np.broadcast_to(type_affordance_mask(f.object_types), (s, k, len(AFFORDANCES))).reshape(s * k, -1)
    results: dict[str, MethodResult] = {}

    rng_seed = session_seed(f.session_id, str(seed))
    chance = Labels(
        chance_labels(np.ones((s, len(SUB_ACTIVITIES)), bool), rng_seed),
        chance_labels(type_mask, rng_seed + 1).reshape(s, k),
    )
    chance_activity = ACTIVITIES[int(np.random.default_rng(rng_seed + 2).integers(len(ACTIVITIES)))]
    results["chance"] = MethodResult(labeling_of(chance, f, "chance", segmentation, chance_activity), float("nan"), "")

    top = Labels(
        max_class_labels(np.ones((s, len(SUB_ACTIVITIES)), bool), model.sub_activity_frequency),
        max_class_labels(type_mask, model.affordance_frequency).reshape(s, k),
    )
    top_activity = ACTIVITIES[int(np.argmax(model.activity_frequency))]
    results["max_class"] = MethodResult(labeling_of(top, f, "max_class", segmentation, top_activity), float("nan"), "")

    for name, additive in (("full", False), ("additive", True)):
        graph = session_graph(f, model.thresholds, additive)
        found = predict(graph, model.weights[name], allowed_from_types(graph))
        descriptor = session_descriptor(labeling_of(found.labels, f, name, segmentation), f)
        activity, truth_trained = (
            ACTIVITIES[int(classifier.predict(descriptor)[0])]
            for classifier in (model.activity, model.activity_truth_trained)
        )
        results[name] = MethodResult(
            labeling_of(found.labels, f, name, segmentation, activity), found.energy, found.backend, truth_trained
        )
    return results


def prediction_rows(session: SessionFeatures, fold: str, results: dict[str, MethodResult]) -> dict[str, list]:
    """Columns of the predictions table (schemas.detection_tables.PREDICTIONS) for one session."""
    f = session.features
    truth = session.truth
    cols: dict[str, list] = {name: [] for name in PREDICTIONS_SCHEMA.names}

    def add(
        method: str,
        segmentation: str,
        target: str,
        segment: int,
        object_id: int,
        start: int,
        end: int,
        predicted: str,
        true: str | None,
        energy: float,
        backend: str,
    ) -> None:
        for name, value in zip(
            cols,
            (
                f.session_id,
                f.subject,
                fold,
                method,
                segmentation,
                target,
                segment,
                object_id,
                start,
                end,
                predicted,
                true,
                energy,
                backend,
            ),
        ):
            cols[name].append(value)

    first, last = int(f.start_frames[0]), int(f.end_frames[-1])
    for method, result in results.items():
        lab = result.labeling
        for t, seg in enumerate(lab.segments):
            true_sub = SUB_ACTIVITIES[int(truth.sub_activity[t])] if truth is not None else None
            add(
                method,
                lab.segmentation,
                "sub_activity",
                t,
                -1,
                seg.start_frame,
                seg.end_frame,
                seg.sub_activity,
                true_sub,
                result.energy,
                result.backend,
            )
            for i, (object_id, affordance) in enumerate(zip(f.object_ids, seg.affordances)):
                true_aff = AFFORDANCES[int(truth.affordance[t, i])] if truth is not None else None
                add(
                    method,
                    lab.segmentation,
                    "affordance",
                    t,
                    object_id,
                    seg.start_frame,
                    seg.end_frame,
                    affordance,
                    true_aff,
                    result.energy,
                    result.backend,
                )
        add(
            method,
            lab.segmentation,
            "activity",
            -1,
            -1,
            first,
            last,
            lab.activity,
            session.activity or None,
            result.energy,
            result.backend,
        )
        if result.activity_truth_trained:
            add(
                method,
                lab.segmentation,
                "activity_truth_trained",
                -1,
                -1,
                first,
                last,
                result.activity_truth_trained,
                session.activity or None,
                result.energy,
                result.backend,
            )
    return cols
