"""Exact MAP by max-product along the chain of segments.

The ATCRF graph's loops all lie inside a segment (object-object and skeleton-object edges); between
segments only temporal edges link a node to the same node one segment later. Treating each
segment's joint state (sub-activity, affordance of object 1, ..., affordance of object K), over the
allowed labels only, as one variable turns the graph into a chain, and Viterbi on that chain is exact.

- A segment's within-segment scores are one numpy grid of shape (|sub|, |aff_1|, ..., |aff_K|): the
  broadcast sum of its unary and pairwise tables.
- The temporal potentials factor per node (skeleton-skeleton, object i - object i), so the message
  into segment t + 1 is formed one variable at a time: replace the earlier segment's axis v by the
  later segment's axis v, maximising over the earlier label (axes 0..v-1 then already hold later
  labels, axes v+1..K still earlier ones). That costs O(states x max(K1, K2)) per
  segment instead of O(states^2).
"""

from __future__ import annotations

import numpy as np

from stages.crf.energy import Potentials
from stages.crf.graph import AllowedLabels, Labels


def _domains(allowed: AllowedLabels, t: int) -> list[np.ndarray]:
    """Allowed label indices of segment t's variables: sub-activity first, then each object."""
    return [np.flatnonzero(allowed.sub_activity[t])] + [np.flatnonzero(m) for m in allowed.affordance[t]]


def segment_state_counts(allowed: AllowedLabels) -> np.ndarray:
    """(S,) the number of joint states of each segment under the label restriction."""
    return allowed.sub_activity.sum(axis=1).astype(np.int64) * np.prod(
        allowed.affordance.sum(axis=2), axis=1, dtype=np.int64
    )


def _placed(table: np.ndarray, axes: tuple[int, ...], ndim: int) -> np.ndarray:
    """`table` reshaped to broadcast along `axes` (increasing) of an ndim-dimensional grid."""
    shape = [1] * ndim
    for axis, n in zip(axes, table.shape):
        shape[axis] = n
    return table.reshape(shape)


def _segment_scores(p: Potentials, t: int, doms: list[np.ndarray]) -> np.ndarray:
    """Within-segment score of every joint state of segment t (nodes, object-object, skeleton-object).

    The grid grows one object axis at a time, adding only the tables that touch the new axis (its
    unary folded into its skeleton-object table), so most additions run on the smaller grids.
    """
    sub = doms[0]
    grid = p.node_s[t, sub]
    for i, labels in enumerate(doms[1:]):
        ndim = i + 2
        with_sub = p.pair_so[t, i][labels][:, sub] + p.node_o[t, i, labels][:, None]
        grid = grid[..., None] + _placed(with_sub.T, (0, ndim - 1), ndim)
        for j, other in enumerate(doms[1 : i + 1]):
            both = p.pair_oo[t, j, i][other][:, labels] + p.pair_oo[t, i, j][labels][:, other].T
            grid = grid + _placed(both, (j + 1, ndim - 1), ndim)
    return grid


def _temporal_tables(p: Potentials, t: int, before: list[np.ndarray], after: list[np.ndarray]) -> list[np.ndarray]:
    """Per variable, the temporal table from segment t to t + 1 restricted to the allowed labels."""
    tables = [p.temp_s[t][before[0]][:, after[0]]]
    tables += [p.temp_o[t, i][before[i + 1]][:, after[i + 1]] for i in range(len(before) - 1)]
    return tables


def _eliminate_axis(message: np.ndarray, v: int, table: np.ndarray) -> np.ndarray:
    """max over the earlier label on axis v of message + table[earlier, later], leaving the later label on axis v.

    A running maximum over the earlier labels: the same arithmetic as one broadcast-and-reduce, without
    the (states x labels) temporary or a strided reduction (faster here: bench/RESULTS.md, "CRF inference").
    """
    shape = list(message.shape)
    shape[v] = table.shape[1]
    rows = _placed(table, (0, v + 1), message.ndim + 1)  # rows[earlier] broadcasts along axis v
    before = (slice(None),) * v
    best = np.add(message[before + (slice(0, 1),)], rows[0])
    candidate = np.empty(shape)
    for earlier in range(1, table.shape[0]):
        np.add(message[before + (slice(earlier, earlier + 1),)], rows[earlier], out=candidate)
        np.maximum(best, candidate, out=best)
    return best


def _temporal_scores(tables: list[np.ndarray], later_state: list[int], shape: tuple[int, ...]) -> np.ndarray:
    """Temporal score of every earlier joint state given the later segment's state."""
    total = np.zeros(shape)
    for v, table in enumerate(tables):
        total += _placed(table[:, later_state[v]], (v,), len(shape))
    return total


def infer_chain(potentials: Potentials, allowed: AllowedLabels) -> tuple[Labels, float]:
    """The highest-scoring labeling over the allowed labels and its energy.

    Forward pass: message[t] = best score of segments 0..t given segment t's joint state. Backward
    pass: the best earlier state for the chosen later state is recomputed from message[t - 1]
    (one O(states) sum), which is cheaper than storing back-pointers at every elimination step.
    Ties go to the lowest joint-state index.
    """
    n_segments = potentials.n_segments
    doms = [_domains(allowed, t) for t in range(n_segments)]
    tables = [_temporal_tables(potentials, t, doms[t], doms[t + 1]) for t in range(n_segments - 1)]
    messages = [_segment_scores(potentials, 0, doms[0])]
    for t in range(1, n_segments):
        message = messages[-1]
        for v, table in enumerate(tables[t - 1]):
            message = _eliminate_axis(message, v, table)
        messages.append(message + _segment_scores(potentials, t, doms[t]))
    states = [[int(i) for i in np.unravel_index(int(messages[-1].argmax()), messages[-1].shape)]]
    for t in range(n_segments - 1, 0, -1):
        earlier = messages[t - 1] + _temporal_scores(tables[t - 1], states[-1], messages[t - 1].shape)
        states.append([int(i) for i in np.unravel_index(int(earlier.argmax()), earlier.shape)])
    states.reverse()
    sub = np.array([doms[t][0][states[t][0]] for t in range(n_segments)], dtype=np.int64)
    aff = np.array(
        [[doms[t][i + 1][states[t][i + 1]] for i in range(potentials.n_objects)] for t in range(n_segments)],
        dtype=np.int64,
    ).reshape(n_segments, potentials.n_objects)
    labels = Labels(sub, aff)
    return labels, potentials.score(labels)
