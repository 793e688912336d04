"""Affordance potentials: maximum-likelihood fits recover known parameters, heatmap samples go
where the potential is high, support surfaces from a depth frame and from resting objects, and
same seed, same targets."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stages.anticipation.heatmaps import (
    HEATMAP_AFFORDANCES,
    MIN_SAMPLES,
    OFFSETS,
    AffordancePotentials,
    Scene,
    fit_potentials,
    measure,
    planar_angle,
    propose_targets,
    scene_at,
    von_mises_mle,
)
from stages.anticipation.supports import Surfaces, depth_surfaces, no_surfaces, resting_surfaces
from stages.features.frame import frame_quantities
from stages.geometry import CY, FY
from tests.anticipation_data import simulated_session

TABLE = Surfaces(np.array([0.8]), np.array([[1.0, -0.5]]), np.array([[2.0, 0.5]]))


def scene(surfaces: Surfaces = TABLE) -> Scene:
    body = np.zeros((7, 3))
    body[:, 2] = 1.6 - 0.1 * np.arange(7)  # head and joints stacked above the origin
    return Scene(body=body, facing=np.array([1.0, 0.0]), surfaces=surfaces, target=None)


def potentials_with(affordance: str, terms: np.ndarray) -> AffordancePotentials:
    a = HEATMAP_AFFORDANCES.index(affordance)
    params = np.zeros((int(OFFSETS[-1]), 2))
    params[OFFSETS[a] : OFFSETS[a + 1]] = terms
    samples = np.zeros(len(HEATMAP_AFFORDANCES), dtype=np.int64)
    samples[a] = 100
    return AffordancePotentials(params, samples)


def test_von_mises_mle_recovers_mean_and_concentration() -> None:
    rng = np.random.default_rng(0)
    mean, kappa = von_mises_mle(rng.vonmises(0.7, 4.0, size=20000))
    assert mean == pytest.approx(0.7, abs=0.02)
    assert kappa == pytest.approx(4.0, rel=0.05)
    assert von_mises_mle(np.full(5, -1.2)) == (pytest.approx(-1.2), 1e4)  # identical angles: the cap


def test_fit_recovers_gaussian_and_von_mises_terms() -> None:
    rng = np.random.default_rng(1)
    rows = np.column_stack([rng.normal(0.1, 0.03, 5000), rng.vonmises(0.5, 3.0, 5000)])
    fitted = fit_potentials({"placeable": list(rows)})
    (mu, sd), (angle, kappa) = fitted.terms("placeable")
    assert (mu, sd) == (pytest.approx(0.1, abs=0.002), pytest.approx(0.03, rel=0.05))
    assert (angle, kappa) == (pytest.approx(0.5, abs=0.03), pytest.approx(3.0, rel=0.08))
    assert fitted.samples[HEATMAP_AFFORDANCES.index("placeable")] == 5000
    # too few examples: a flat potential
    few = fit_potentials({"placeable": list(rows[: MIN_SAMPLES - 1])})
    assert np.all(few.log_potential("placeable", scene(), rng.normal(size=(10, 3))) == 0)


def test_samples_concentrate_where_the_potential_is_high() -> None:
    # placed on the table, in front of the person
    potentials = potentials_with("placeable", np.array([[0.0, 0.02], [0.0, 8.0]]))
    targets, points, weights = propose_targets(
        potentials, "placeable", scene(), np.array([1.2, 0.3, 1.0]), 300, np.random.default_rng(2)
    )
    assert weights.sum() == pytest.approx(1.0)
    assert len(points) > 25**3  # the lattice and the table's points
    assert np.median(TABLE.distance(targets)) < 0.02
    angles = planar_angle(np.array([1.0, 0.0]), targets - scene().head)
    assert np.mean(np.abs(angles) < 0.6) > 0.9
    # a flat potential spreads the same draws over the whole lattice
    flat = AffordancePotentials(potentials.params, np.zeros_like(potentials.samples))
    spread, _, _ = propose_targets(flat, "placeable", scene(), np.array([1.2, 0.3, 1.0]), 300, np.random.default_rng(2))
    assert np.median(TABLE.distance(spread)) > 0.1


def test_same_seed_same_targets() -> None:
    potentials = potentials_with("reachable", np.r_[np.tile([0.5, 0.1], (7, 1)), [[0.0, 2.0]]].reshape(8, 2))
    draw = [
        propose_targets(potentials, "reachable", scene(), np.zeros(3), 5, np.random.default_rng(7))[0].tobytes()
        for _ in range(2)
    ]
    assert draw[0] == draw[1]
    other = propose_targets(potentials, "reachable", scene(), np.zeros(3), 5, np.random.default_rng(8))[0]
    assert other.tobytes() != draw[0]


def test_target_terms_measure_around_the_target() -> None:
    s = scene()
    with_target = Scene(s.body, s.facing, s.surfaces, target=np.array([1.0, 0.0, 0.8]))
    # a point beside the target, on the person's side of it: distance 0.1, angle 0
    values = measure("pourable", with_target, np.array([[0.9, 0.0, 0.8]]))
    assert values[0] == pytest.approx([0.1, 0.0])
    assert np.isnan(measure("pourable", s, np.zeros((1, 3)))).all()  # no target: the terms are left out
    assert np.isnan(measure("placeable", scene(no_surfaces()), np.zeros((1, 3)))[:, 0]).all()


def test_depth_frame_gives_its_horizontal_plane() -> None:
    # a floor 0.5 m below the camera in the lower rows (as far as 5 m), a wall 3 m away above
    rows = np.arange(480, dtype=np.float64)[:, None]
    floor = 500.0 * FY / np.maximum(rows - CY, 1e-9)
    depth = np.where((rows > CY) & (floor <= 5000), floor, 3000.0) * np.ones((1, 640))
    planes = depth_surfaces(depth)
    assert planes.n_surfaces == 1
    assert planes.heights[0] == pytest.approx(-0.5, abs=0.01)
    assert planes.lower[0, 0] > 0.5 and planes.upper[0, 0] < 5.0
    assert depth_surfaces(np.zeros((4, 4))).n_surfaces == 0
    with pytest.raises(ValueError, match="two-dimensional"):
        depth_surfaces(np.zeros(4))


def test_resting_heights_from_the_frames_seen_so_far() -> None:
    frames = frame_quantities(simulated_session(1, "arranging_objects"))
    early = resting_surfaces(frames, 20, contact_m=0.15)
    assert early.n_surfaces >= 1
    first = frames.centroids[0]
    # every object rests at the start, so each lies on (within a few cm of) a surface
    assert np.all(early.distance(first) < 0.05)
    # only frames 0..until are read: a later change does not matter
    later = frames.centroids.copy()
    later[21:] += 1.0
    moved = resting_surfaces(replace(frames, centroids=later), 20, contact_m=0.15)
    assert moved.heights.tobytes() == early.heights.tobytes()
    at = scene_at(frames, 20, early)
    assert np.linalg.norm(at.facing) == pytest.approx(1.0)
