"""Metrics rows of one fold from its predictions table (Table 1's columns).

Ground-truth segmentation is scored per node (a segment's sub-activity, an object's affordance in
a segment, a session's activity): each counts once, as in the paper.
"""

from __future__ import annotations

import numpy as np

from schemas.vocab import ACTIVITIES, AFFORDANCES, SUB_ACTIVITIES
from stages.evaluation.metrics import classification_scores

# activity_truth_trained: the activity by the classifier trained on ground-truth labelings (stages.detection.label)
VOCABULARY = {
    "sub_activity": SUB_ACTIVITIES,
    "affordance": AFFORDANCES,
    "activity": ACTIVITIES,
    "activity_truth_trained": ACTIVITIES,
}


def detection_metrics(predictions, fold: str, subject: str, task: str = "detection") -> dict[str, list]:
    """Metric columns (schemas.detection_tables.METRICS_SCHEMA) from an Arrow predictions table (or
    any table with its method, segmentation, target, predicted and truth columns), rows of `task`."""
    cols: dict[str, list] = {
        n: []
        for n in ("method", "task", "target", "segmentation", "fold", "subject", "horizon_s", "metric", "value", "n")
    }
    data = predictions.filter(predictions.column("truth").is_valid()).to_pydict()
    groups: dict[tuple[str, str, str], list[int]] = {}
    for i, key in enumerate(zip(data["method"], data["segmentation"], data["target"])):
        groups.setdefault(key, []).append(i)
    for (method, segmentation, target), rows in sorted(groups.items()):
        index = {name: k for k, name in enumerate(VOCABULARY[target])}
        truth = np.array([index[data["truth"][i]] for i in rows])
        predicted = np.array([index[data["predicted"][i]] for i in rows])
        scores = classification_scores(truth, predicted, len(index)).as_dict()
        for metric, value in scores.items():
            for name, v in zip(
                cols, (method, task, target, segmentation, fold, subject, None, metric, float(value), len(rows))
            ):
                cols[name].append(v)
    return cols
