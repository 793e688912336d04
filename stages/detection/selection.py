"""The SSVM's C and loss chosen by leave-one-subject-out cross-validation inside one fold's training
subjects, and the cross-fitted labelings of those training sessions.

For every training subject h (an inner fold), the full model is fitted on the other training
subjects at every grid point and labels h's sessions on their ground-truth segmentation. A grid
point's criterion is the mean over inner folds of (sub-activity micro P/R + affordance micro P/R) / 2
on the held-out subject; the chosen point is the argmax (ties to the first in grid order). The outer
fold's test subject is never among `train`, so it is never seen.

Cost: the inner fits run with their own (looser) epsilon and iteration cap, and along each loss the
C values are fitted in increasing order, each warm-started from the previous working set
(stages.crf.learning). Every graph is binned once with the outer fold's thresholds (fitted on all its
training sessions, which the inner held-out subject belongs to: the bins see its features, never its
labels).

The inner predictions at the chosen point are the cross-fitted labelings: each training session
labelled by a model that never saw its subject. The activity classifier is fitted on them, as it is
applied to predicted labelings at test time.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from schemas.vocab import AFFORDANCES, SUB_ACTIVITIES
from stages.crf.graph import AllowedLabels, Labels
from stages.crf.inference import predict
from stages.crf.learning import LossKind, TrainingExample, WorkingSet, fit_ssvm
from stages.evaluation.metrics import classification_scores

log = logging.getLogger(__name__)

DEFAULT_C_GRID = (0.1, 1.0)
DEFAULT_LOSSES: tuple[LossKind, ...] = ("segment_normalised", "hamming")


@dataclass(frozen=True)
class InnerExample:
    """One training session as the inner folds see it: its subject, graph and ground truth."""

    session_id: str
    subject: str
    example: TrainingExample  # ground truth allowed by its restriction
    test_allowed: AllowedLabels  # the type restriction a test session gets


@dataclass(frozen=True)
class GridScore:
    held_out: str  # the inner fold's held-out subject
    C: float
    loss: str
    sub_activity_micro: float
    affordance_micro: float
    iterations: int
    converged: bool

    @property
    def criterion(self) -> float:
        return 0.5 * (self.sub_activity_micro + self.affordance_micro)


@dataclass(frozen=True)
class Selection:
    C: float
    loss: LossKind
    scores: tuple[GridScore, ...]  # every (inner fold, grid point)
    crossfit: dict[str, Labels]  # session id -> labels predicted at the chosen point by the inner fold holding it out

    def criteria(self) -> dict[tuple[float, str], float]:
        return mean_criteria(self.scores)


def micro(truth: list[np.ndarray], predicted: list[np.ndarray], n_classes: int) -> float:
    return classification_scores(np.concatenate(truth), np.concatenate(predicted), n_classes).micro_pr


def select_hyperparameters(
    examples: list[InnerExample],
    C_grid: tuple[float, ...] = DEFAULT_C_GRID,
    losses: tuple[LossKind, ...] = DEFAULT_LOSSES,
    epsilon: float = 0.05,
    max_iterations: int = 20,
) -> Selection:
    """Leave-one-subject-out over the subjects of `examples` (see module docstring)."""
    subjects = sorted({e.subject for e in examples})
    if len(subjects) < 2:
        raise ValueError(f"select_hyperparameters: needs two training subjects or more, got {subjects}")
    if not C_grid or not losses:
        raise ValueError("select_hyperparameters: empty grid")
    scores: list[GridScore] = []
    predictions: dict[tuple[float, str], dict[str, Labels]] = {}
    for held_out in subjects:
        inner_train = [e.example for e in examples if e.subject != held_out]
        inner_test = [e for e in examples if e.subject == held_out]
        for loss in losses:
            warm: WorkingSet | None = None
            for C in sorted(C_grid):
                result = fit_ssvm(
                    inner_train, C=C, epsilon=epsilon, loss=loss, max_iterations=max_iterations, warm_start=warm
                )
                warm = result.working_set
                labels = {
                    e.session_id: predict(e.example.graph, result.weights, e.test_allowed).labels for e in inner_test
                }
                predictions.setdefault((C, loss), {}).update(labels)
                scores.append(
                    GridScore(
                        held_out,
                        C,
                        loss,
                        micro(
                            [e.example.labels.sub_activity for e in inner_test],
                            [labels[e.session_id].sub_activity for e in inner_test],
                            len(SUB_ACTIVITIES),
                        ),
                        micro(
                            [e.example.labels.affordance.ravel() for e in inner_test],
                            [labels[e.session_id].affordance.ravel() for e in inner_test],
                            len(AFFORDANCES),
                        ),
                        result.iterations,
                        result.converged,
                    )
                )
                log.info("inner fold %s, C %g, loss %s: criterion %.4f", held_out, C, loss, scores[-1].criterion)
    criteria = mean_criteria(scores)
    # grid order: losses as given, C as given; max keeps the first of equal values
    C, loss = max(((C, loss) for loss in losses for C in C_grid), key=lambda point: criteria[point])
    return Selection(C, loss, tuple(scores), predictions[(C, loss)])


def mean_criteria(scores: list[GridScore] | tuple[GridScore, ...]) -> dict[tuple[float, str], float]:
    """(C, loss) -> the criterion's mean over the inner folds."""
    points: dict[tuple[float, str], list[float]] = {}
    for s in scores:
        points.setdefault((s.C, s.loss), []).append(s.criterion)
    return {point: float(np.mean(values)) for point, values in points.items()}
