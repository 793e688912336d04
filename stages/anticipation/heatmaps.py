"""Affordance potentials (paper section 4.1, Eq. 1), their fit, heatmaps and target sampling.

The potential of a candidate target point q for an affordance is a product of Gaussian distance
terms and von Mises angle terms, in three groups:
- 'body' (drinkable, reachable): the distance from q to the head and to each of FEATURE_JOINTS,
  and the angle of q around the head from the head's facing direction;
- 'target' (pourable with its pour-to object, cleaner with its cleanable one): the distance from
  q to the target object's centroid, and the angle of q around the target from the direction
  target -> head (where around the target, as the person sees it);
- 'surface' (placeable, openable, closeable): the distance from q to the closest support surface
  (stages.anticipation.supports) and the angle of q around the head from its facing direction.
Angles are signed and planar (the x, y parts, as in FEATURES_SPEC 6), in (-pi, pi]. The head's
facing direction is the horizontal normal of the shoulder line, up x (right - left shoulder): the
front of the body whatever side of the camera it faces (the head joint's orientation is kept
verbatim in OpenNI axes with an unsettled convention, stages.features.frame).

Fit: each term by maximum likelihood on the training fold, from the moved object's centroid at
the last frame of every ground-truth segment in which it had the affordance, the references (the
body, the target object, the surfaces seen so far) taken at the segment's first frame, which is
what an anticipation at the segment's start sees. Gaussian: the sample mean and standard
deviation (floored at SD_FLOOR); von Mises: the circular mean and the concentration solving
I1(k)/I0(k) = mean resultant length. An affordance with fewer than MIN_SAMPLES examples (or a
target affordance whose segment has no target object) gets a flat potential. A term whose
reference is missing at anticipation time (no surface seen, no target object) is left out.

Heatmap: the potential over candidate points, a cubic lattice around a reference (the head for
'body', the target for 'target', the object itself for 'surface') plus points on the support
surfaces; targets are drawn from it with replacement, with probability proportional to the
potential, by a seeded numpy Generator. Log-potentials are up to an additive constant (the von
Mises normaliser is left out), which normalising the heatmap removes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.feature_tables import FEATURE_JOINTS
from schemas.vocab import AFFORDANCE_INDEX
from stages.anticipation.supports import Surfaces, observed_surfaces
from stages.features.frame import FrameQuantities

GROUP_OF = {
    "drinkable": "body",
    "reachable": "body",
    "pourable": "target",
    "cleaner": "target",
    "placeable": "surface",
    "openable": "surface",
    "closeable": "surface",
}
HEATMAP_AFFORDANCES: tuple[str, ...] = tuple(GROUP_OF)
TARGET_OF = {"pourable": "pourto", "cleaner": "cleanable"}
BODY_POINTS: tuple[str, ...] = ("HEAD", *FEATURE_JOINTS)
GAUSSIAN, VON_MISES = "gaussian", "von_mises"
TERMS: dict[str, tuple[tuple[str, str], ...]] = {
    "body": (*((GAUSSIAN, f"distance_{j.lower()}") for j in BODY_POINTS), (VON_MISES, "head_angle")),
    "target": ((GAUSSIAN, "target_distance"), (VON_MISES, "target_angle")),
    "surface": ((GAUSSIAN, "surface_distance"), (VON_MISES, "head_angle")),
}
N_TERMS = [len(TERMS[GROUP_OF[a]]) for a in HEATMAP_AFFORDANCES]
OFFSETS = np.r_[0, np.cumsum(N_TERMS)]
MIN_SAMPLES = 3
SD_FLOOR = 1e-3  # m or rad: a term fitted on identical values stays finite
MAX_KAPPA = 1e4
DEFAULT_HALF_WIDTH_M = 0.6
DEFAULT_STEP_M = 0.05
_NECK, _RIGHT_SHOULDER, _LEFT_SHOULDER = (FEATURE_JOINTS.index(j) for j in ("NECK", "RIGHT_SHOULDER", "LEFT_SHOULDER"))


@dataclass(frozen=True)
class Scene:
    """The references of the potentials at one frame."""

    body: np.ndarray  # (len(BODY_POINTS), 3): the head, then FEATURE_JOINTS
    facing: np.ndarray  # (2,) unit planar facing direction of the head
    surfaces: Surfaces
    target: np.ndarray | None  # (3,) the target object's centroid, or None

    @property
    def head(self) -> np.ndarray:
        return self.body[0]


def facing_direction(joints: np.ndarray) -> np.ndarray:
    """(2,) unit planar front of the body from FEATURE_JOINTS positions (J, 3) (module docstring)."""
    across = joints[_RIGHT_SHOULDER, :2] - joints[_LEFT_SHOULDER, :2]
    front = np.array([-across[1], across[0]])  # z x across, planar
    norm = np.linalg.norm(front)
    return front / norm if norm > 0 else np.array([1.0, 0.0])


def scene_at(frames: FrameQuantities, t: int, surfaces: Surfaces, target: int | None = None) -> Scene:
    """The scene at position `t` of `frames`; `target` an object index or None."""
    joints = frames.joints[t]
    head = joints[_NECK] - frames.joints_rel_head[t, _NECK]
    return Scene(
        body=np.vstack([head, joints]),
        facing=facing_direction(joints),
        surfaces=surfaces,
        target=None if target is None else frames.centroids[t, target].copy(),
    )


def planar_angle(reference: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """(P,) signed angle from the planar `reference` (2,) to the x, y parts of `vectors` (P, 3)."""
    v = vectors[:, :2]
    return np.arctan2(reference[0] * v[:, 1] - reference[1] * v[:, 0], v @ reference)


def measure(affordance: str, scene: Scene, points: np.ndarray) -> np.ndarray:
    """(P, n_terms) the terms' quantities (distances, angles) of `points` (P, 3) for
    `affordance`, in TERMS order; NaN where the term's reference is missing."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    group = GROUP_OF[affordance]
    if group == "body":
        distances = np.linalg.norm(points[:, None] - scene.body[None], axis=2)
        return np.column_stack([distances, planar_angle(scene.facing, points - scene.head)])
    if group == "target":
        if scene.target is None:
            return np.full((len(points), 2), np.nan)
        toward_head = scene.head[:2] - scene.target[:2]
        norm = np.linalg.norm(toward_head)
        reference = toward_head / norm if norm > 0 else scene.facing
        return np.column_stack(
            [np.linalg.norm(points - scene.target, axis=1), planar_angle(reference, points - scene.target)]
        )
    distance = scene.surfaces.distance(points)
    distance[~np.isfinite(distance)] = np.nan
    return np.column_stack([distance, planar_angle(scene.facing, points - scene.head)])


def von_mises_mle(angles: np.ndarray) -> tuple[float, float]:
    """Circular mean and concentration (maximum likelihood) of `angles`."""
    from scipy.optimize import brentq
    from scipy.special import i0e, i1e

    c, s = np.cos(angles).mean(), np.sin(angles).mean()
    mean = float(np.arctan2(s, c))
    r = float(np.hypot(c, s))
    if r < 1e-9:
        return mean, 0.0
    if i1e(MAX_KAPPA) / i0e(MAX_KAPPA) <= r:
        return mean, MAX_KAPPA
    return mean, float(brentq(lambda k: i1e(k) / i0e(k) - r, 1e-12, MAX_KAPPA, xtol=1e-12))


def fit_terms(affordance: str, values: np.ndarray) -> np.ndarray:
    """(n_terms, 2) maximum-likelihood parameters of `affordance`'s terms from `values` (n, n_terms)."""
    out = np.zeros((len(TERMS[GROUP_OF[affordance]]), 2))
    for i, (kind, _) in enumerate(TERMS[GROUP_OF[affordance]]):
        column = values[:, i]
        if kind == GAUSSIAN:
            out[i] = column.mean(), max(float(column.std()), SD_FLOOR)
        else:
            out[i] = von_mises_mle(column)
    return out


@dataclass(frozen=True)
class AffordancePotentials:
    """Parameters of every term: rows OFFSETS[a]..OFFSETS[a + 1] belong to HEATMAP_AFFORDANCES[a];
    (mean, sd) for a Gaussian term, (mean, kappa) for a von Mises one."""

    params: np.ndarray  # (OFFSETS[-1], 2) float64
    samples: np.ndarray  # (len(HEATMAP_AFFORDANCES),) int64 training examples

    def terms(self, affordance: str) -> np.ndarray:
        a = HEATMAP_AFFORDANCES.index(affordance)
        return self.params[OFFSETS[a] : OFFSETS[a + 1]]

    def log_potential(self, affordance: str, scene: Scene, points: np.ndarray) -> np.ndarray:
        """(P,) log-potential of `points` up to a constant (module docstring)."""
        values = measure(affordance, scene, points)
        if self.samples[HEATMAP_AFFORDANCES.index(affordance)] < MIN_SAMPLES:
            return np.zeros(len(values))
        total = np.zeros(len(values))
        for (kind, _), (mean, spread), column in zip(TERMS[GROUP_OF[affordance]], self.terms(affordance), values.T):
            if kind == GAUSSIAN:
                term = -0.5 * ((column - mean) / spread) ** 2 - np.log(spread)
            else:
                term = spread * (np.cos(column - mean) - 1.0)
            total += np.where(np.isnan(column), 0.0, term)
        return total


def fit_potentials(examples: dict[str, list[np.ndarray]]) -> AffordancePotentials:
    """The potentials from per-affordance rows of measured term quantities (`measure` of the
    object's end position in its segment's scene); affordances without enough rows are flat."""
    params = np.zeros((int(OFFSETS[-1]), 2))
    samples = np.zeros(len(HEATMAP_AFFORDANCES), dtype=np.int64)
    for a, name in enumerate(HEATMAP_AFFORDANCES):
        rows = [r for r in examples.get(name, []) if np.isfinite(r).all()]
        samples[a] = len(rows)
        if len(rows) >= MIN_SAMPLES:
            params[OFFSETS[a] : OFFSETS[a + 1]] = fit_terms(name, np.vstack(rows))
    return AffordancePotentials(params, samples)


def potential_examples(
    frames: FrameQuantities,
    segments: list[tuple[int, int]],
    affordances: np.ndarray,
    contact_m: float,
    into: dict[str, list[np.ndarray]],
) -> None:
    """Append to `into` the measured terms of one session's labelled segments: `segments` the
    (first, last) positions, `affordances` (S, K) their affordance indices (module docstring)."""
    wanted = {AFFORDANCE_INDEX[a]: a for a in HEATMAP_AFFORDANCES}
    for (first, last), row in zip(segments, affordances):
        present = [(k, wanted[int(i)]) for k, i in enumerate(row) if int(i) in wanted]
        if not present:
            continue
        surfaces = observed_surfaces(frames, first, contact_m)
        for k, name in present:
            target = None
            if name in TARGET_OF:
                others = [j for j, i in enumerate(row) if int(i) == AFFORDANCE_INDEX[TARGET_OF[name]] and j != k]
                if not others:
                    continue
                target = others[0]
            scene = scene_at(frames, first, surfaces, target)
            into.setdefault(name, []).append(measure(name, scene, frames.centroids[last, k][None])[0])


def lattice_centre(affordance: str, scene: Scene, position: np.ndarray) -> np.ndarray:
    """Where the candidate lattice is centred: the head, the target, or the object at `position`."""
    group = GROUP_OF[affordance]
    if group == "body":
        return scene.head
    if group == "target" and scene.target is not None:
        return scene.target
    return np.asarray(position, dtype=np.float64)


def candidate_points(
    centre: np.ndarray, surfaces: Surfaces, half_width: float = DEFAULT_HALF_WIDTH_M, step: float = DEFAULT_STEP_M
) -> np.ndarray:
    """(P, 3) a cubic lattice `step` apart within `half_width` of `centre`, then points on the surfaces."""
    axis = np.arange(-half_width, half_width + step / 2, step)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3) + centre
    return np.concatenate([grid, surfaces.lattice(step)])


def heatmap(potentials: AffordancePotentials, affordance: str, scene: Scene, points: np.ndarray) -> np.ndarray:
    """(P,) the potential over `points`, normalised to sum to 1."""
    log = potentials.log_potential(affordance, scene, points)
    weights = np.exp(log - log.max())
    return weights / weights.sum()


def sample_targets(points: np.ndarray, weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) points drawn with replacement with probability `weights`."""
    return points[rng.choice(len(points), size=n, p=weights)]


def propose_targets(
    potentials: AffordancePotentials,
    affordance: str,
    scene: Scene,
    position: np.ndarray,
    n: int,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`n` sampled targets for an object at `position` with `affordance`, and the heatmap they
    came from: (targets (n, 3), candidate points (P, 3), weights (P,))."""
    points = candidate_points(lattice_centre(affordance, scene, position), scene.surfaces)
    weights = heatmap(potentials, affordance, scene, points)
    return sample_targets(points, weights, n, rng), points, weights
