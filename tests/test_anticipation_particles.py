"""The particle methods: weights from the augmented CRF energy (against an independent
computation), determinism, their trajectories and their parameters."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stages.anticipation.methods import anticipate, current_label_terms
from stages.anticipation.observe import observe, observed_past
from stages.anticipation.particles import (
    Particle,
    kept_chains,
    particle_energies,
    path_of,
    resegmented,
    voted_segments,
)
from stages.anticipation.proposal import Chain
from stages.anticipation.trajectories import RIGHT_HAND, future_frames
from stages.segmentation.candidates import SegmentationParams, label_candidate, to_frame_numbers
from tests.anticipation_data import (
    TEST,
    augmented_energy,
    fold_models,
    fold_motion,
    fold_segmentation_terms,
    simulated_session,
)


@pytest.fixture(scope="module")
def setting():
    detection, model = fold_models()
    past = observe(simulated_session(*TEST[0]), 200, "ground_truth", detection, model.stride)
    return detection, model, fold_motion(), past


def test_particle_energies_are_the_augmented_crf_energy(setting) -> None:
    """Each particle's energy plus its current label's terms is the energy of the whole past graph
    augmented with its future segments over its own future frames, up to one constant."""
    detection, _, _, past = setting
    t, k = past.observed_until, past.n_objects
    start = past.frames.centroids[t, 0]
    hand = past.frames.joints[t, 4] if past.frames.joints.shape[1] > 4 else past.frames.centroids[t, 0]
    cases = [  # (chain, mover, curve end): one future segment, or two with a one-frame second
        (Chain(int(past.labels.sub_activity[-1]), 3, (1,), ((0,) * k,), (12,), 1.0), 0, start + [0.2, 0.1, 0.0]),
        (Chain(4, 0, (2, 5), ((3,) * k, (1,) * k), (9, 1), 1.0), RIGHT_HAND, hand + [0.0, 0.3, 0.1]),
        (Chain(7, 5, (6,), ((2,) * k,), (20,), 1.0), None, None),
    ]
    particles = []
    for chain, mover, end in cases:
        if mover is None:
            particles.append(Particle(chain, None, np.empty((0, 3)), 0.0))
            continue
        first = start if mover == 0 else hand
        curve = np.linspace(first, end, chain.lengths[0] + 1)
        particles.append(Particle(chain, mover, path_of(chain, first, curve), 0.0))
    got = particle_energies(past, particles, detection)
    got = got + current_label_terms(past, detection)[[p.chain.current for p in particles]]
    expected = []
    for p in particles:
        c = p.chain
        span = c.remaining + sum(c.lengths) + 2
        path = p.path if p.mover is not None else np.repeat(past.frames.centroids[t, :1], span, axis=0)
        frames = future_frames(past.frames, path, 0 if p.mover is None else p.mover)
        expected.append(augmented_energy(past, detection, frames, c))
    assert np.allclose(np.diff(got), np.diff(expected))
    assert abs(np.diff(got)).max() > 1e-6  # the particles differ: the test can fail


def test_particles_are_deterministic_and_carry_trajectories(setting) -> None:
    detection, model, motion, past = setting
    for method in ("atcrf", "full", "full_no_types"):
        runs = [
            anticipate(method, past, model, detection, [14, 140], np.random.default_rng(seed), motion=motion)
            for seed in (3, 3, 4)
        ]
        a, b, c = runs
        for x, y in zip(a, b):
            for h, g in zip(x, y):
                assert h.weight == g.weight and h.sub_activity.tobytes() == g.sub_activity.tobytes()
                assert (h.trajectory is None) == (g.trajectory is None)
                if h.trajectory is not None:
                    assert h.trajectory.tobytes() == g.trajectory.tobytes()
        assert abs(sum(h.weight for h in a[1]) - 1) < 1e-9
        moving = [h.trajectory for h in a[1] if h.trajectory is not None]
        assert all(t.shape == (140, 3) and np.isfinite(t).all() for t in moving)
        if method == "full":  # sampled lengths and trajectories: another seed, another answer
            assert any(h.weight != g.weight for h, g in zip(a[1], c[1])) or len(a[1]) != len(c[1])


def test_particle_methods_need_a_motion_model_and_sensible_counts(setting) -> None:
    detection, model, motion, past = setting
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="needs the fold's motion model"):
        anticipate("atcrf", past, model, detection, [14], rng)
    with pytest.raises(ValueError, match="keep <= n_particles"):
        anticipate("atcrf", past, model, detection, [14], rng, motion=motion, n_particles=5, keep=6)


def online_segments(frames, detection, params: SegmentationParams) -> list[tuple[int, int]]:
    """(start_frame, end_frame) of the observed prefix `frames` segmented online, each candidate
    labelled afresh (the plain reference of `resegmented`)."""

    def label(c):
        return label_candidate(frames, c, detection, params.feature_stride)[0]

    return list(to_frame_numbers(voted_segments(frames, detection, params, label), frames))


def test_the_online_segmentation_follows_the_learnt_length_prior(setting) -> None:
    """'full' segments the past with the fold's learnt segmentation terms: without a length prior
    the DP cuts the observed prefix into many short segments, with the prior learnt on the training
    sessions it finds about as many as the ground truth has."""
    detection, model, _, _ = setting
    session = simulated_session(*TEST[0])
    past = observe(session, session.n_frames - 1, "heuristic", detection, model.stride)
    n_true = len(session.ground_truth.segments)  # type: ignore[union-attr]
    without = online_segments(past.frames, detection, SegmentationParams(feature_stride=model.stride, n_moves=2))
    found = online_segments(past.frames, detection, replace(fold_segmentation_terms(), n_moves=2))
    assert len(without) > 2 * n_true
    assert abs(len(found) - n_true) <= n_true // 2
    numbers = past.frames.frame_numbers
    assert found[0][0] == numbers[0] and found[-1][1] == numbers[-1]
    assert all(b + 1 == c for (_, b), (c, _) in zip(found, found[1:]))  # contiguous


def test_the_resegmented_past_is_the_observed_past_of_the_online_segments(setting) -> None:
    """The re-segmented past (one shared feature builder, the voted candidate's labelled past
    reused) is what observing the online segments afresh gives: segments, features and labels."""
    detection, model, _, _ = setting
    session = simulated_session(*TEST[0])
    past = observe(session, 150, "heuristic", detection, model.stride)
    params = replace(fold_segmentation_terms(), n_moves=3, feature_stride=model.stride, seed=5)
    found = resegmented(past, detection, params, model.contact_m)
    segments = online_segments(past.frames, detection, params)
    fresh = observed_past(past.session_id, "dp_moves", past.frames, segments, detection, model.stride, model.contact_m)
    assert found.segmentation == "dp_moves" and len(segments) > 1
    assert found.starts.tolist() == fresh.starts.tolist() and found.ends.tolist() == fresh.ends.tolist()
    for kind in ("object", "skeleton", "object_object", "skeleton_object", "temporal_object", "temporal_skeleton"):
        assert np.array_equal(found.features.array(kind), fresh.features.array(kind), equal_nan=True)
    assert np.array_equal(found.labels.sub_activity, fresh.labels.sub_activity)
    assert np.array_equal(found.labels.affordance, fresh.labels.affordance)
    assert np.array_equal(found.contact, fresh.contact)


def test_the_kept_particles_are_the_best_label_chains() -> None:
    """Particles of one label chain (here drawn with other lengths) weigh as one chain, which
    keeps its best particle; `keep` counts chains, so the copies of one chain cannot crowd out
    the others."""
    a, b = Chain(1, 3, (2,), ((0,),), (10,), 0.5), Chain(1, 3, (4,), ((0,),), (10,), 0.5)
    particles = [Particle(c, None, np.empty((0, 3)), 0.0) for c in (a, replace(a, lengths=(12,)), b)]
    weights = np.array([0.2, 0.3, 0.4])
    (w1, i1), (w2, i2) = kept_chains(particles, weights, 2)
    assert (i1, i2) == (1, 2) and w1 == pytest.approx(5 / 9) and w2 == pytest.approx(4 / 9)
    assert kept_chains(particles, weights, 1) == [(1.0, 1)]
    # keeping the two best particles instead would keep chain a twice and drop b
