"""Exact MAP as the paper's mixed-integer program (Eq. 11-12), solved with OR-Tools CP-SAT.

Variables: a binary indicator y[node, k] per node and allowed label with one label per node
(sum_k y[node, k] = 1), and per edge and label pair an indicator z <= y_a, z <= y_b,
y_a + y_b - z <= 1, so z = y_a * y_b at every integral point (Eq. 12). The objective is the energy,
maximised. The two directed object-object edges of a pair share the same z (their tables are summed).
With `marginal_constraints` the program also states sum_b z[a, b] = y_a and sum_a z[a, b] = y_b: implied at
every integral point (so the optimum is unchanged) but a much tighter relaxation for the solver.

CP-SAT needs integer coefficients: every potential is multiplied by `scale` and rounded, the solver
maximises that integer objective, and the returned labeling is then re-scored with the exact float
energy. The labeling is therefore optimal for the rounded energy; its float energy is within
(number of terms) x 0.5 / scale of the true optimum.

The model is built inside the call (CP-SAT models do not pickle) and solved with one worker and a
fixed seed, so a call is deterministic and uses one core. `linearization_level = 2` makes CP-SAT use
the full LP relaxation: on random CAD-120-sized potentials it cut the solve time many times over
(bench/RESULTS.md, "CRF inference").
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from stages.crf.energy import Potentials
from stages.crf.graph import AllowedLabels, Labels

_INT64_HEADROOM = 2**62


@dataclass(frozen=True)
class MipSolution:
    labels: Labels
    energy: float  # exact float energy of `labels`
    optimal: bool  # CP-SAT proved optimality (False only when a time limit stopped it)
    build_seconds: float
    solve_seconds: float
    n_variables: int


def infer_mip(
    potentials: Potentials,
    allowed: AllowedLabels,
    scale: float = 1e6,
    marginal_constraints: bool = True,
    time_limit_s: float | None = None,
) -> MipSolution:
    """The highest-scoring labeling over the allowed labels by CP-SAT (see module docstring)."""
    from ortools.sat.python import cp_model

    started = time.perf_counter()
    p = potentials
    n_segments, n_objects = p.n_segments, p.n_objects
    model = cp_model.CpModel()
    variables: list[cp_model.IntVar] = []
    coefficients: list[int] = []

    def objective_term(value: float, var: cp_model.IntVar) -> None:
        rounded = int(round(float(value) * scale))
        if rounded:
            variables.append(var)
            coefficients.append(rounded)

    def node(mask: np.ndarray, unary: np.ndarray) -> dict[int, cp_model.IntVar]:
        indicators = {int(k): model.new_bool_var("") for k in np.flatnonzero(mask)}
        model.add_exactly_one(indicators.values())
        for k, var in indicators.items():
            objective_term(unary[k], var)
        return indicators

    def edge(first: dict[int, cp_model.IntVar], second: dict[int, cp_model.IntVar], table: np.ndarray) -> None:
        pair: dict[tuple[int, int], cp_model.IntVar] = {}
        for a, ya in first.items():
            for b, yb in second.items():
                if not marginal_constraints and round(float(table[a, b]) * scale) == 0:
                    continue  # without marginal constraints an edge indicator matters only through its score
                z = model.new_bool_var("")
                model.add(z <= ya)
                model.add(z <= yb)
                model.add(ya + yb - z <= 1)
                objective_term(table[a, b], z)
                pair[a, b] = z
        if marginal_constraints:
            for a, ya in first.items():
                model.add(sum(pair[a, b] for b in second) == ya)
            for b, yb in second.items():
                model.add(sum(pair[a, b] for a in first) == yb)

    sub = [node(allowed.sub_activity[t], p.node_s[t]) for t in range(n_segments)]
    aff = [[node(allowed.affordance[t, i], p.node_o[t, i]) for i in range(n_objects)] for t in range(n_segments)]
    for t in range(n_segments):
        for i in range(n_objects):
            edge(aff[t][i], sub[t], p.pair_so[t, i])
            for j in range(i + 1, n_objects):
                edge(aff[t][i], aff[t][j], p.pair_oo[t, i, j] + p.pair_oo[t, j, i].T)
        if t + 1 < n_segments:
            edge(sub[t], sub[t + 1], p.temp_s[t])
            for i in range(n_objects):
                edge(aff[t][i], aff[t + 1][i], p.temp_o[t, i])
    if coefficients and max(abs(c) for c in coefficients) * len(coefficients) >= _INT64_HEADROOM:
        raise ValueError(f"infer_mip: potentials x scale {scale:g} overflow CP-SAT's 64-bit objective; lower the scale")
    model.maximize(cp_model.LinearExpr.weighted_sum(variables, coefficients))
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = 0
    solver.parameters.linearization_level = 2
    if time_limit_s is not None:
        solver.parameters.max_time_in_seconds = float(time_limit_s)
    built = time.perf_counter()
    status = solver.solve(model)
    solved = time.perf_counter()
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        raise RuntimeError(f"infer_mip: CP-SAT found no labeling (status {solver.status_name(status)})")

    def chosen(indicators: dict[int, cp_model.IntVar]) -> int:
        return next(k for k, var in indicators.items() if solver.boolean_value(var))

    labels = Labels(
        np.array([chosen(sub[t]) for t in range(n_segments)], dtype=np.int64),
        np.array([[chosen(aff[t][i]) for i in range(n_objects)] for t in range(n_segments)], dtype=np.int64).reshape(
            n_segments, n_objects
        ),
    )
    return MipSolution(
        labels=labels,
        energy=p.score(labels),
        optimal=status == cp_model.OPTIMAL,
        build_seconds=built - started,
        solve_seconds=solved - built,
        n_variables=len(model.proto.variables),
    )
