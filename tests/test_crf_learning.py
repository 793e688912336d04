"""Structural SVM: separable data is fitted exactly, the cutting plane converges as stated, determinism."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stages.crf.graph import FeatureSizes, Labels
from stages.crf.inference import predict
from stages.crf.learning import TrainingExample, fit_ssvm, labeling_loss, loss_unaries, solve_simplex_qp
from stages.crf.synthetic import label_revealing_dataset

SIZES = FeatureSizes(16, 14, 4, 4, 4, 4)


def dataset(seed: int, noise: float, n_sessions: int = 12) -> list[TrainingExample]:
    rng = np.random.default_rng(seed)
    return [
        TrainingExample(g, y, a)
        for g, y, a in label_revealing_dataset(rng, n_sessions, 3, (0.5, 0.5), SIZES, noise=noise)
    ]


def training_loss(examples, weights) -> float:
    return sum(labeling_loss(e.labels, predict(e.graph, weights, e.allowed).labels) for e in examples)


def test_separable_problem_reaches_zero_training_loss():
    examples = dataset(0, noise=0.0)
    result = fit_ssvm(examples, C=1.0, epsilon=0.01)
    assert result.converged
    assert training_loss(examples, result.weights) == 0.0


@pytest.mark.parametrize("loss", ["hamming", "segment_normalised"])
def test_noisy_problem_dual_rises_monotonically_and_the_gap_closes(loss):
    C, epsilon = 1.0, 0.01
    examples = dataset(1, noise=0.25)
    result = fit_ssvm(examples, C=C, epsilon=epsilon, loss=loss)
    assert result.converged and result.iterations > 3
    dual = np.array(result.dual_history)
    primal = np.array(result.primal_history)
    assert (np.diff(dual) >= -1e-12).all()
    # weak duality at every iterate, and the final gap within C * epsilon (plus the QP's own tolerance)
    assert (primal[1:] >= dual - 1e-9).all()
    assert primal[-1] - dual[-1] <= C * epsilon * (1 + 1e-3) + 1e-12


def weights_digest() -> str:
    """sha256 of the weights fitted on a noisy problem (what the fresh processes print)."""
    return hashlib.sha256(fit_ssvm(dataset(2, noise=0.2), C=0.1).weights.flat().tobytes()).hexdigest()


def test_fresh_processes_fit_byte_identical_weights():
    """Two fits in fresh interpreters with different hash seeds and BLAS thread counts, and one
    in this process after other tests ran: the same bytes, so the weights depend on the data and
    parameters only (not on str hashing, global random state, threads or what ran before)."""
    tests = Path(__file__).resolve().parent
    path = os.pathsep.join([str(tests.parent), str(tests), os.environ.get("PYTHONPATH", "")])
    digests = []
    for hash_seed, threads in (("0", "1"), ("12345", "2")):
        env = {**os.environ, "PYTHONPATH": path, "PYTHONHASHSEED": hash_seed, "OPENBLAS_NUM_THREADS": threads}
        run = subprocess.run(
            [sys.executable, "-c", "import test_crf_learning as t; print(t.weights_digest())"],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        digests.append(run.stdout.strip())
    assert len(digests[0]) == 64
    assert digests[0] == digests[1] == weights_digest()


def test_loss_unaries_reproduce_the_loss():
    truth = Labels(np.array([0, 3]), np.array([[1, 2], [4, 0]]))
    predicted = Labels(np.array([0, 5]), np.array([[1, 7], [4, 2]]))
    for kind in ("hamming", "segment_normalised"):
        sub, aff = loss_unaries(truth, kind)
        direct = (
            sub[np.arange(2), predicted.sub_activity].sum()
            + aff[np.arange(2)[:, None], np.arange(2), predicted.affordance].sum()
        )
        assert direct == pytest.approx(labeling_loss(truth, predicted, kind))
    assert labeling_loss(truth, predicted, "hamming") == 3.0
    assert labeling_loss(truth, predicted, "segment_normalised") == pytest.approx(2 / 10 + 2 * 2 / (2 * 12))


def test_simplex_qp_matches_a_closed_form():
    # max a1 + 2 a2 - 1/2 (a1^2 + a2^2) on a1 + a2 = 1, a >= 0: a2 - a1 = 1 -> a = (0, 1)
    gram = np.eye(2)
    alpha = solve_simplex_qp(gram, np.array([1.0, 2.0]), np.array([1.0, 0.0]), tolerance=1e-12)
    np.testing.assert_allclose(alpha, [0.0, 1.0], atol=1e-12)
    # interior optimum: linear (1, 1.5) -> a2 - a1 = 0.5 -> a = (0.25, 0.75)
    alpha = solve_simplex_qp(gram, np.array([1.0, 1.5]), np.array([1.0, 0.0]), tolerance=1e-12)
    np.testing.assert_allclose(alpha, [0.25, 0.75], atol=1e-9)


def test_ground_truth_outside_the_restriction_is_refused():
    example = dataset(3, noise=0.0, n_sessions=1)[0]
    allowed = example.allowed.affordance.copy()
    allowed[0, 0] = False
    allowed[0, 0, (example.labels.affordance[0, 0] + 1) % 12] = True
    bad = TrainingExample(example.graph, example.labels, type(example.allowed)(example.allowed.sub_activity, allowed))
    with pytest.raises(ValueError, match="not allowed"):
        fit_ssvm([bad])
