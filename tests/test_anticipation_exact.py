"""The faster anticipation code gives the same floats as the straightforward one it replaced.

References (the code before the speed-ups, written plainly here): the future's features from
frames repeated over the whole extent the futures reach, one `Potentials.score` per future
chain, a beam that builds every candidate chain before keeping the best, and np.nanpercentile
over a NaN-padded gather for the hand heights. Everything is compared for exact equality (the
faster code does the same floating-point operations in the same order), but the energies and
the weights made from them, to 1e-12 (the reference sums the current segment's zeroed node terms
too), on three simulated sessions, both segmentations, every third anticipation point; and end to
end, ATCRF-discrete's and markov's hypotheses and weights against the references' composed the
same way.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stages.anticipation.augmented import FutureEnergy, repeat_last_frame
from stages.anticipation.hypotheses import NULL_SUB_ACTIVITY
from stages.anticipation.methods import (
    BEAM_WIDTH,
    Chain,
    Proposal,
    anticipate,
    chain_futures,
    current_labels,
    horizon_hypotheses,
)
from stages.anticipation.observe import observe
from stages.anticipation.online import anticipation_points
from stages.crf.energy import Potentials, compute_potentials
from stages.crf.graph import Labels
from stages.detection.examples import session_graph
from stages.features.segment import SegmentFeatureBuilder, features_for_segments
from tests.anticipation_data import TEST, fold_models, simulated_session

HORIZONS = [14, 42, 140]
SESSIONS = [*TEST, (5, "taking_food")]
KEYS = ("start_frames", "end_frames", "middle_frames", "n_sampled", "centroid_imputed_fraction")


@pytest.fixture(scope="module")
def setting():
    detection, model = fold_models()
    pasts = []
    for subject, activity in SESSIONS:
        session = simulated_session(subject, activity)
        for segmentation in ("ground_truth", "heuristic"):
            pasts += [
                observe(session, t, segmentation, detection, model.stride, model.contact_m)
                for t in anticipation_points(session)[::3]
            ]
    return detection, model, pasts


def start(past, detection, model) -> tuple[list[tuple[int, float]], bool]:
    ended = int(past.labels.sub_activity[-1]) == NULL_SUB_ACTIVITY
    return current_labels(past, detection, model.temperature, ended), ended


def reference_chains(proposal: Proposal, past, n_future: int, currents, ended: bool) -> list[Chain]:
    """The beam building every candidate as a Chain, then keeping the BEAM_WIDTH most probable."""
    sub = past.labels.sub_activity
    before = int(sub[-2]) if len(sub) > 1 else None
    current_aff = tuple(int(a) for a in past.labels.affordance[-1])
    beam = [Chain(s, 0 if ended else proposal.remaining(s, past.elapsed), (), (), (), p) for s, p in currents]
    while any(c.covered() < n_future for c in beam):
        grown = []
        for c in beam:
            if c.covered() >= n_future:
                grown.append(c)
                continue
            last = c.subs[-1] if c.subs else c.current
            previous = c.subs[-2] if len(c.subs) > 1 else (c.current if c.subs else before)
            affs = proposal.affordances(c.affs[-1] if c.affs else current_aff)
            for s, p in zip(*proposal.next_subs(previous, last)):
                a = tuple(int(x) for x in affs[s])
                grown.append(
                    Chain(
                        c.current,
                        c.remaining,
                        (*c.subs, int(s)),
                        (*c.affs, a),
                        (*c.lengths, proposal.length(int(s))),
                        c.probability * p,
                    )
                )
        beam = sorted(grown, key=lambda c: -c.probability)[:BEAM_WIDTH]
    return beam


def firsts(past, chains: list[Chain]) -> tuple[np.ndarray, np.ndarray]:
    """Distinct (start, length) of the chains' first future segments and each chain's row."""
    t = past.observed_until
    pairs = np.array([(t + 1 + c.remaining, c.lengths[0]) if c.subs else (t + 1, 1) for c in chains])
    distinct, index = np.unique(pairs, axis=0, return_inverse=True)
    return distinct, index.ravel()


def reference_features(future: FutureEnergy, past, middles: np.ndarray, extent: int):
    """The synthetic chain's features from the frames repeated over the whole extent."""
    frames = repeat_last_frame(past.frames, extent, future.origin)
    numbers, now = frames.frame_numbers, future.now
    segments = [(int(numbers[0]), int(numbers[now])), (int(numbers[now + 1]),) * 2, (int(numbers[now + 2]),) * 2]
    base = features_for_segments(frames, segments, future.stride)
    builder = SegmentFeatureBuilder(frames, future.stride)
    p = len(middles)
    rows = np.r_[0, np.ones(p + 1, dtype=np.int64)]
    earlier = np.r_[np.full(p, future.current_middle), now + 1]
    later = np.r_[middles - future.origin, now + 2]
    b = base.arrays
    arrays = replace(
        b,
        object=b.object[rows],
        skeleton=b.skeleton[rows],
        object_object=b.object_object[rows],
        skeleton_object=b.skeleton_object[rows],
        temporal_object=builder.temporal_object_edges(earlier, later),
        temporal_skeleton=builder.temporal_skeleton_edges(earlier, later),
    )
    return replace(base, arrays=arrays, **{k: getattr(base, k)[rows] for k in KEYS})


def reference_energies(future: FutureEnergy, index: np.ndarray, chains: list[Chain], pot: Potentials) -> np.ndarray:
    """One Potentials.score per chain over its own rows of the potentials, less the current
    segment's node terms (the proposal's)."""
    p = pot.temp_s.shape[0] - 1
    out = []
    for row, c in zip(index, chains):
        m = len(c.subs)
        if m == 0:
            out.append(0.0)
            continue
        nodes = np.r_[0, np.ones(m, dtype=np.int64)]
        temporal = np.r_[row, np.full(max(m - 1, 0), p)].astype(np.int64)[:m]
        current_out = np.zeros_like(pot.node_o[:1]), np.zeros_like(pot.node_s[:1])
        chain = Potentials(
            np.concatenate([current_out[0], pot.node_o[nodes[1:]]]),
            np.concatenate([current_out[1], pot.node_s[nodes[1:]]]),
            np.concatenate([np.zeros_like(pot.pair_oo[:1]), pot.pair_oo[nodes[1:]]]),
            np.concatenate([np.zeros_like(pot.pair_so[:1]), pot.pair_so[nodes[1:]]]),
            pot.temp_o[temporal],
            pot.temp_s[temporal],
        )
        k = len(future.current_affordances)
        aff = np.vstack([future.current_affordances, np.array(c.affs, dtype=np.int64).reshape(m, k)])
        out.append(chain.score(Labels(np.array([c.current, *c.subs], dtype=np.int64), aff)))
    return np.array(out)


def same_arrays(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in a.__dataclass_fields__)


def test_the_beam_is_the_reference_beam(setting) -> None:
    detection, model, pasts = setting
    for past in pasts:
        proposal = Proposal(past, model, order=2)
        currents, ended = start(past, detection, model)
        assert proposal.chains(past, 140, currents, ended) == reference_chains(proposal, past, 140, currents, ended)


def test_future_features_and_energies_are_the_references(setting) -> None:
    detection, model, pasts = setting
    weights = detection.weights["full"]
    for past in pasts:
        chains = Proposal(past, model, order=2).chains(past, 140, *start(past, detection, model))
        distinct, index = firsts(past, chains)
        future = FutureEnergy(past, detection.thresholds, weights)
        middles = future.first_middles(distinct[:, 0], distinct[:, 1])
        extent = int((distinct[:, 0] + distinct[:, 1]).max()) - past.observed_until
        got, expected = future.synthetic_features(middles), reference_features(future, past, middles, max(extent, 2))
        assert same_arrays(got.arrays, expected.arrays)
        assert all(np.array_equal(getattr(got, k), getattr(expected, k)) for k in KEYS)
        pot = future.potentials(middles)
        assert same_arrays(pot, compute_potentials(session_graph(expected, detection.thresholds, False), weights))
        energies = future.energies(
            index, [c.current for c in chains], [c.subs for c in chains], [c.affs for c in chains], pot
        )
        assert np.allclose(energies, reference_energies(future, index, chains, pot), rtol=0, atol=1e-12)


def test_hypotheses_and_weights_are_the_references(setting) -> None:
    detection, model, pasts = setting
    weights = detection.weights["full"]
    for past in pasts:
        proposal = Proposal(past, model, order=2)
        chains = reference_chains(proposal, past, 140, *start(past, detection, model))
        distinct, index = firsts(past, chains)
        future = FutureEnergy(past, detection.thresholds, weights)
        middles = future.first_middles(distinct[:, 0], distinct[:, 1])
        extent = int((distinct[:, 0] + distinct[:, 1]).max()) - past.observed_until
        graph = session_graph(reference_features(future, past, middles, max(extent, 2)), detection.thresholds, False)
        energies = reference_energies(future, index, chains, compute_potentials(graph, weights))
        log_weight = np.log([c.probability for c in chains]) + energies / model.temperature
        probabilities = np.array([c.probability for c in chains])
        for method, w in (("atcrf_discrete", np.exp(log_weight - log_weight.max())), ("markov", probabilities)):
            expected = horizon_hypotheses(chain_futures(chains, w, past, 140), HORIZONS, 10)
            got = anticipate(method, past, model, detection, HORIZONS, np.random.default_rng(0))
            for a, b in zip(got, expected):
                assert [h.weight for h in a] == pytest.approx([h.weight for h in b], rel=1e-12)
                assert all(np.array_equal(x.sub_activity, y.sub_activity) for x, y in zip(a, b))
                assert all(np.array_equal(x.affordance, y.affordance) for x, y in zip(a, b))


def test_hand_height_percentiles_are_nanpercentile_of_the_padded_gather(setting) -> None:
    _, _, pasts = setting
    for past in pasts[::4]:
        builder = SegmentFeatureBuilder(past.frames, past.features.stride)
        seg = builder.sample(past.starts, past.ends)
        n = seg.n_sampled
        rank = np.arange(int(n.max()))
        heights = past.frames.hand_height_rel_head[
            np.minimum(seg.starts[:, None] + rank * seg.stride, seg.ends[:, None])
        ]
        heights[rank[None, :] >= n[:, None]] = np.nan
        expected = np.nanpercentile(heights, [10, 90], axis=1).transpose(1, 2, 0).reshape(len(n), 4)
        assert np.array_equal(builder._plain._hand_height_percentiles(seg), expected)
