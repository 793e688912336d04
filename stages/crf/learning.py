"""Structural SVM learning of the CRF weights (paper Eq. 14-15), 1-slack cutting plane.

Problem (margin rescaling, Joachims, Finley and Yu 2009, "Cutting-plane training of structural SVMs",
Alg. 4; the original used SVM^struct with -w 3, FEATURES_SPEC 5.5), over n training sessions:

    min_w  1/2 |w|^2 + C xi
    s.t.   for every joint labeling (ybar_1..ybar_n):
           (1/n) sum_i w . [Psi_i(y_i) - Psi_i(ybar_i)]  >=  (1/n) sum_i Delta(y_i, ybar_i) - xi

Each iteration finds, for the current w, every session's most violated labeling
argmax_y Delta(y_i, y) + w . Psi_i(y) exactly (the Hamming loss is a unary term, so this is ordinary
MAP inference with shifted node scores: chain elimination stays exact, where the paper relaxed it).
Their average is one new constraint (g, l). Training stops when the new constraint is violated by at
most epsilon more than the working set's slack xi; otherwise it joins the working set and the dual QP
of the working set is re-solved.

What is monotone: the dual objective of the working set never decreases (a new constraint adds a
dual variable at 0, and the QP solver only ascends). The primal objective P(w) = 1/2 |w|^2 + C H(w),
with H(w) the exact hinge (the average most-violated loss-augmented margin), is evaluated at every
iterate; it is an upper bound on the optimum, need not decrease from one iterate to the next, and at
termination P(w) - dual <= C epsilon.

The loss (parameter `loss`): "hamming" counts wrongly labelled nodes, each object and sub-activity
node weighing 1 (the paper's unnormalised Hamming loss); "segment_normalised" is the original code's
(FEATURES_SPEC 5.4): a wrong sub-activity node costs 2 / K2, a wrong object node 2 / (N1 K1), N1 the
session's number of objects.

Scaling the loss by a constant lambda only rescales C: (w, xi) -> (lambda w, lambda xi) maps the
problem with loss lambda Delta and C onto the one with Delta and C / lambda, and lambda w labels as w
does. The paper's factor 2 (it sums |y_ik - yhat_ik| over both indicators of a wrong node) is such a
constant. The original's normalisation is not: relative to "hamming" it scales sub-activity errors by
2 / K2 and object errors by 2 / (N1 K1), so an affordance error weighs 1 / (1.2 N1) of a sub-activity
error, less in sessions with many objects. It changes the relative weight of the two targets and of
sessions, hence the solution, not only the effective C (which under "hamming" at the same C is about
K2 / 2 = 5 times smaller for sub-activity errors and N1 K1 / 2 = 6 N1 times smaller for affordance
errors than the original's). Both C and the loss are therefore chosen by cross-validation
(stages.detection.selection).

Warm start (`warm_start`): a constraint (g, l) of the working set is the average of fixed labelings,
valid for any w and any C, so the working set of a fit at one C (same examples, same loss) is a valid
start at another; the dual is rescaled onto the new simplex sum(alpha) = C and the cutting plane goes
on from there. Along an increasing C path this saves most of the oracle calls.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from stages.crf.energy import (
    Weights,
    compute_potentials,
    feature_rows,
    joint_feature,
    label_classes,
    summed_joint_feature,
)
from stages.crf.graph import K_AFFORDANCES as K1
from stages.crf.graph import K_SUB_ACTIVITIES as K2
from stages.crf.graph import AllowedLabels, Labels, SegmentGraph
from stages.crf.inference import DEFAULT_MAX_CHAIN_STATES, infer

log = logging.getLogger(__name__)

LossKind = Literal["hamming", "segment_normalised"]


@dataclass(frozen=True)
class TrainingExample:
    graph: SegmentGraph
    labels: Labels  # ground truth, complete
    allowed: AllowedLabels  # must allow the ground truth


def node_loss_weights(n_segments: int, n_objects: int, loss: LossKind) -> tuple[float, float]:
    """The cost of one wrongly labelled (sub-activity node, object node)."""
    if loss == "hamming":
        return 1.0, 1.0
    if loss == "segment_normalised":
        return 2.0 / K2, 2.0 / (max(n_objects, 1) * K1)
    raise ValueError(f"unknown loss {loss!r} (expected 'hamming' or 'segment_normalised')")


def labeling_loss(truth: Labels, predicted: Labels, loss: LossKind = "hamming") -> float:
    """Delta(truth, predicted)."""
    n_segments, n_objects = truth.affordance.shape
    sub_cost, aff_cost = node_loss_weights(n_segments, n_objects, loss)
    return float(
        sub_cost * np.count_nonzero(truth.sub_activity != predicted.sub_activity)
        + aff_cost * np.count_nonzero(truth.affordance != predicted.affordance)
    )


def loss_unaries(truth: Labels, loss: LossKind) -> tuple[np.ndarray, np.ndarray]:
    """Delta(truth, .) as additive node terms: (S, K2) and (S, K, K1), the cost on every wrong label."""
    s, k = truth.affordance.shape
    sub_cost, aff_cost = node_loss_weights(s, k, loss)
    sub = sub_cost * (1.0 - np.eye(K2)[truth.sub_activity])
    aff = aff_cost * (1.0 - np.eye(K1)[truth.affordance]).reshape(s, k, K1)
    return sub, aff


@dataclass
class SsvmResult:
    weights: Weights
    primal_history: list[float] = field(default_factory=list)  # P(w) at each iterate
    dual_history: list[float] = field(default_factory=list)  # working-set dual after each QP solve
    iterations: int = 0
    converged: bool = False
    seconds: float = 0.0
    oracle_seconds: float = 0.0  # loss-augmented inference and Psi
    qp_seconds: float = 0.0
    n_constraints: int = 0
    working_set: WorkingSet | None = field(default=None, repr=False)  # the final cutting planes, for a warm start


class WorkingSet:
    """Constraints (g_c, l_c) of the 1-slack QP with their Gram matrix; row 0 is the trivial g = 0, l = 0
    (ybar = y), which makes xi >= 0 and lets the dual live on the simplex sum(alpha) = C."""

    def __init__(self, dimension: int, C: float):
        self.g = np.zeros((8, dimension))
        self.l = np.zeros(1)
        self.gram = np.zeros((1, 1))
        self.alpha = np.array([C])

    @property
    def size(self) -> int:
        return self.l.shape[0]

    def rescaled(self, C: float) -> WorkingSet:
        """The same constraints with the dual moved onto the simplex of another C."""
        copy = WorkingSet.__new__(WorkingSet)
        copy.g, copy.l, copy.gram = self.g.copy(), self.l.copy(), self.gram.copy()
        copy.alpha = self.alpha * (C / self.alpha.sum())
        return copy

    def add(self, g: np.ndarray, mean_loss: float) -> None:
        m = self.size
        if m == self.g.shape[0]:
            self.g = np.concatenate([self.g, np.zeros_like(self.g)])
        products = self.g[:m] @ g
        self.gram = np.block([[self.gram, products[:, None]], [products[None, :], np.array([[g @ g]])]])
        self.g[m] = g
        self.l = np.append(self.l, mean_loss)
        self.alpha = np.append(self.alpha, 0.0)

    def weights(self) -> np.ndarray:
        """w = sum_c alpha_c g_c over the support (alpha > 0) only: a few rows of a long matrix."""
        support = np.flatnonzero(self.alpha)
        return self.alpha[support] @ self.g[support]

    def dual(self) -> float:
        return float(self.alpha @ self.l - 0.5 * self.alpha @ self.gram @ self.alpha)

    def slack(self) -> float:
        """max_c l_c - g_c . w at w = weights(), from the Gram matrix (g_c . w = (gram alpha)_c): no pass over g."""
        return float(np.max(self.l - self.gram @ self.alpha))


def solve_simplex_qp(
    gram: np.ndarray, linear: np.ndarray, alpha: np.ndarray, tolerance: float, max_steps: int = 200_000
) -> np.ndarray:
    """max_a linear . a - 1/2 a' gram a over {a >= 0, sum a = const} by pairwise (SMO) ascent from `alpha`.

    Each step moves weight from the support variable with the lowest gradient to the variable with
    the highest, by the exact 1-D optimum, so the objective never decreases. Stops when the two
    gradients differ by at most `tolerance` (then the QP's duality gap is at most sum(a) x tolerance).
    """
    a = alpha.copy()
    gradient = linear - gram @ a
    for _ in range(max_steps):
        up = int(np.argmax(gradient))
        down = int(np.argmin(np.where(a > 0, gradient, np.inf)))
        gap = gradient[up] - gradient[down]
        if gap <= tolerance:
            break
        curvature = gram[up, up] + gram[down, down] - 2.0 * gram[up, down]
        step = a[down] if curvature <= 0 else min(a[down], gap / curvature)
        a[up] += step
        a[down] = 0.0 if step == a[down] else a[down] - step
        gradient -= step * (gram[up] - gram[down])  # rows: the Gram matrix is symmetric, rows are contiguous
    return a


def fit_ssvm(
    examples: list[TrainingExample],
    C: float = 0.1,
    epsilon: float = 0.01,
    loss: LossKind = "hamming",
    max_iterations: int = 1000,
    max_chain_states: int = DEFAULT_MAX_CHAIN_STATES,
    warm_start: WorkingSet | None = None,
) -> SsvmResult:
    """Train the CRF weights by the 1-slack cutting-plane structural SVM (see module docstring).

    `warm_start`: the working set of an earlier fit on the same examples with the same loss (any C).
    Deterministic: no randomness, and inference breaks ties by label order.
    """
    if not examples:
        raise ValueError("fit_ssvm: no training examples")
    started = time.perf_counter()
    sizes = examples[0].graph.sizes
    for index, example in enumerate(examples):
        if example.graph.sizes != sizes:
            raise ValueError(f"fit_ssvm: example {index} has feature sizes {example.graph.sizes}, expected {sizes}")
        if (
            not example.allowed.allows(example.labels)
            or (example.labels.sub_activity < 0).any()
            or (example.labels.affordance < 0).any()
        ):
            raise ValueError(
                f"fit_ssvm: example {index}'s ground truth is incomplete or not allowed by its label restriction"
            )
    n = len(examples)
    graphs = [_float_graph(e.graph) for e in examples]
    psi_true = np.mean([joint_feature(g, e.labels) for g, e in zip(graphs, examples)], axis=0)
    stacked_rows = tuple(np.concatenate(block) for block in zip(*(feature_rows(g) for g in graphs)))
    augment = [loss_unaries(e.labels, loss) for e in examples]
    if warm_start is None:
        working = WorkingSet(psi_true.shape[0], C)
        w = np.zeros_like(psi_true)
    else:
        if warm_start.g.shape[1] != psi_true.shape[0]:
            raise ValueError(f"fit_ssvm: warm start of dimension {warm_start.g.shape[1]}, expected {psi_true.shape[0]}")
        working = warm_start.rescaled(C)
        working.alpha = solve_simplex_qp(working.gram, working.l, working.alpha, tolerance=1e-3 * epsilon)
        w = working.weights()
    result = SsvmResult(weights=Weights.zeros(sizes))
    for iteration in range(1, max_iterations + 1):
        tick = time.perf_counter()
        weights = Weights.from_flat(w, sizes)
        violator_classes = []
        violator_loss = 0.0
        for graph, example, (sub_loss, aff_loss) in zip(graphs, examples, augment):
            potentials = compute_potentials(graph, weights).plus_unary(sub_loss, aff_loss)
            found = infer(potentials, example.allowed, max_chain_states=max_chain_states)
            violator_classes.append(label_classes(graph, found.labels))
            violator_loss += labeling_loss(example.labels, found.labels, loss)
        # sum_i Psi_i(ybar_i) in one pass over every session's stacked rows
        psi_violator = summed_joint_feature(
            stacked_rows, tuple(np.concatenate(block) for block in zip(*violator_classes))
        )
        g = psi_true - psi_violator / n
        mean_loss = violator_loss / n
        result.oracle_seconds += time.perf_counter() - tick
        hinge = max(0.0, mean_loss - float(w @ g))
        slack = max(0.0, working.slack())
        result.primal_history.append(0.5 * float(w @ w) + C * hinge)
        result.iterations = iteration
        log.info(
            "ssvm iteration %d: primal %.6g, dual %.6g, hinge %.6g, working-set slack %.6g, constraints %d",
            iteration,
            result.primal_history[-1],
            working.dual(),
            hinge,
            slack,
            working.size,
        )
        if hinge <= slack + epsilon:
            result.converged = True
            break
        tick = time.perf_counter()
        working.add(g, mean_loss)
        working.alpha = solve_simplex_qp(working.gram, working.l, working.alpha, tolerance=1e-3 * epsilon)
        w = working.weights()
        result.dual_history.append(working.dual())
        result.qp_seconds += time.perf_counter() - tick
    if not result.converged:
        log.warning("ssvm stopped after %d iterations without reaching epsilon %g", max_iterations, epsilon)
    result.weights = Weights.from_flat(w, sizes)
    result.n_constraints = working.size
    result.working_set = working
    result.seconds = time.perf_counter() - started
    return result


def _float_graph(graph: SegmentGraph) -> SegmentGraph:
    """The graph with float64 features, converted once instead of at every oracle call."""
    return replace(
        graph,
        phi_o=np.asarray(graph.phi_o, dtype=np.float64),
        phi_s=np.asarray(graph.phi_s, dtype=np.float64),
        phi_oo=np.asarray(graph.phi_oo, dtype=np.float64),
        phi_so=np.asarray(graph.phi_so, dtype=np.float64),
        phi_to=np.asarray(graph.phi_to, dtype=np.float64),
        phi_ts=np.asarray(graph.phi_ts, dtype=np.float64),
    )
