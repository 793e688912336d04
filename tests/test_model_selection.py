"""C and loss by inner leave-one-subject-out (stages.detection.selection) on synthetic CRF problems,
warm starts, and why the loss normalisation is more than a rescaling of C."""

from __future__ import annotations

import numpy as np
import pytest

from stages.crf.graph import FeatureSizes
from stages.crf.inference import predict
from stages.crf.learning import TrainingExample, fit_ssvm
from stages.crf.synthetic import label_revealing_dataset
from stages.detection.selection import InnerExample, mean_criteria, select_hyperparameters

SIZES = FeatureSizes(16, 14, 4, 4, 4, 4)


def inner_examples(seed: int, noise: float, subjects: tuple[str, ...] = ("A", "B", "C"), per_subject: int = 4):
    rng = np.random.default_rng(seed)
    sessions = label_revealing_dataset(rng, per_subject * len(subjects), 3, (0.5, 0.5), SIZES, noise=noise)
    return [
        InnerExample(f"s{i}", subjects[i // per_subject], TrainingExample(g, y, a), a)
        for i, (g, y, a) in enumerate(sessions)
    ]


def test_the_chosen_point_is_the_argmax_of_the_inner_scores():
    examples = inner_examples(0, noise=0.0)
    # C = 1e-6 leaves w near 0 (every node takes its first allowed label); C = 1 separates the data
    selection = select_hyperparameters(examples, C_grid=(1e-6, 1.0), losses=("hamming",), epsilon=0.01)
    criteria = selection.criteria()
    assert criteria[(1.0, "hamming")] > 0.85
    assert criteria[(1e-6, "hamming")] < criteria[(1.0, "hamming")] - 0.2
    assert (selection.C, selection.loss) == (1.0, "hamming")
    assert {s.held_out for s in selection.scores} == {"A", "B", "C"}
    assert len(selection.scores) == 3 * 2


def test_the_argmax_is_the_first_best_point_in_grid_order():
    examples = inner_examples(0, noise=0.0)
    selection = select_hyperparameters(examples, C_grid=(1.0, 2.0), losses=("segment_normalised", "hamming"))
    criteria = selection.criteria()
    order = [(1.0, "segment_normalised"), (2.0, "segment_normalised"), (1.0, "hamming"), (2.0, "hamming")]
    best = max(criteria.values())
    assert (selection.C, selection.loss) == next(p for p in order if criteria[p] == best)
    assert mean_criteria(selection.scores) == criteria


def test_crossfit_labels_come_from_a_model_that_never_saw_the_session():
    examples = inner_examples(1, noise=0.3)
    selection = select_hyperparameters(examples, C_grid=(0.5,), losses=("hamming",), epsilon=0.01, max_iterations=500)
    for held_out in ("A", "B", "C"):
        others = [e.example for e in examples if e.subject != held_out]
        weights = fit_ssvm(others, C=0.5, epsilon=0.01, loss="hamming", max_iterations=500).weights
        for e in (e for e in examples if e.subject == held_out):
            independent = predict(e.example.graph, weights, e.test_allowed).labels
            np.testing.assert_array_equal(selection.crossfit[e.session_id].sub_activity, independent.sub_activity)
            np.testing.assert_array_equal(selection.crossfit[e.session_id].affordance, independent.affordance)
    # and the inner models labelled the held-out sessions imperfectly: these are predictions, not the truth
    assert any(
        (selection.crossfit[e.session_id].affordance != e.example.labels.affordance).any()
        or (selection.crossfit[e.session_id].sub_activity != e.example.labels.sub_activity).any()
        for e in examples
    )


def test_one_subject_is_refused():
    with pytest.raises(ValueError, match="two training subjects"):
        select_hyperparameters(inner_examples(0, 0.0, subjects=("A",)))


def test_a_warm_start_reaches_the_cold_optimum_in_fewer_iterations():
    examples = [e.example for e in inner_examples(2, noise=0.25)]
    small = fit_ssvm(examples, C=0.1, epsilon=0.001, loss="hamming")
    cold = fit_ssvm(examples, C=1.0, epsilon=0.001, loss="hamming")
    warm = fit_ssvm(examples, C=1.0, epsilon=0.001, loss="hamming", warm_start=small.working_set)
    assert cold.converged and warm.converged
    assert warm.iterations < cold.iterations
    # both within C epsilon of the same optimum: their primal objectives agree to that tolerance
    assert warm.primal_history[-1] == pytest.approx(cold.primal_history[-1], abs=2 * 1.0 * 0.001)


@pytest.mark.slow
def test_the_loss_normalisation_is_not_a_rescaling_of_C():
    """If segment_normalised were hamming / lambda, then w_hamming(C) = lambda w_normalised(C / lambda)
    (module docstring of stages.crf.learning). For the constants the normalisation has (K2 / 2 = 5 for
    sub-activity nodes, N1 K1 / 2 = 6 or 12 for object nodes with one or two objects), the two differ."""
    examples = [e.example for e in inner_examples(3, noise=0.3, per_subject=2)]
    C = 1.0
    hamming = fit_ssvm(examples, C=C, epsilon=1e-3, loss="hamming", max_iterations=2000)
    assert hamming.converged
    w = hamming.weights.flat()
    for scale in (5.0, 6.0, 12.0):
        normalised = fit_ssvm(
            examples, C=C / scale, epsilon=1e-3 / scale, loss="segment_normalised", max_iterations=2000
        )
        assert normalised.converged
        rescaled = scale * normalised.weights.flat()
        assert np.linalg.norm(w - rescaled) > 0.05 * np.linalg.norm(w)
