"""Support surfaces seen so far (paper section 4.1): where objects can be put down.

Two sources, as ANTICIPATION.md piece 1 says:
- the horizontal planes of the first depth frame where a session has one (`depth_surfaces`):
  the image back-projected into canonical metres, its points binned by height, and every height
  bin holding at least `min_share` of the points and more than either neighbour a plane, with
  the horizontal extent of its points (5th to 95th percentile in x and y, so a few stray points
  of a wall do not stretch it). Walls and people spread over many heights and form no peak;
- else the heights at which objects were seen resting over frames 0..t (`resting_surfaces`):
  an object rests at a frame when its centroid was observed (not imputed), moved less than
  `still_m` since the previous frame and no hand is within `contact_m` of it. Resting heights
  closer than `merge_m` form one surface at their median height, its extent the resting
  positions' range padded by `pad_m` on every side. A centroid rests above the surface by half
  the object's height; the surface is put at the centroid's height because the placeable
  potential's distance term is fitted on the same centroids, so the offset is part of what it
  learns.

A surface is a horizontal rectangle; the distance of a point to the surfaces is the Euclidean
distance to the nearest point of the nearest rectangle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.feature_tables import FEATURE_JOINTS
from stages.features.frame import FrameQuantities
from stages.geometry import openni_mm_to_canonical, pixel_to_openni_mm

HANDS = (FEATURE_JOINTS.index("RIGHT_HAND"), FEATURE_JOINTS.index("LEFT_HAND"))
DEFAULT_STILL_M = 0.005
DEFAULT_MERGE_M = 0.05
DEFAULT_PAD_M = 0.15
DEFAULT_BIN_M = 0.02
DEFAULT_MIN_SHARE = 0.05


@dataclass(frozen=True)
class Surfaces:
    """S horizontal rectangles: height z (m) and extent lower..upper in (x, y)."""

    heights: np.ndarray  # (S,)
    lower: np.ndarray  # (S, 2)
    upper: np.ndarray  # (S, 2)

    @property
    def n_surfaces(self) -> int:
        return int(self.heights.shape[0])

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(P,) distance of each of `points` (P, 3) to the nearest surface; inf when there is none."""
        points = np.asarray(points, dtype=np.float64)
        if not self.n_surfaces:
            return np.full(points.shape[0], np.inf)
        nearest_xy = np.clip(points[:, None, :2], self.lower[None], self.upper[None])  # (P, S, 2)
        offset = np.concatenate(
            [points[:, None, :2] - nearest_xy, points[:, None, 2:] - self.heights[None, :, None]], 2
        )
        return np.linalg.norm(offset, axis=2).min(axis=1)

    def lattice(self, step: float) -> np.ndarray:
        """(Q, 3) points on every surface, `step` apart in x and y (candidate targets)."""
        out = [np.empty((0, 3))]
        for z, low, high in zip(self.heights, self.lower, self.upper):
            xs = np.arange(low[0], high[0] + step / 2, step)
            ys = np.arange(low[1], high[1] + step / 2, step)
            gx, gy = np.meshgrid(xs, ys, indexing="ij")
            out.append(np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1))
        return np.concatenate(out)


def no_surfaces() -> Surfaces:
    return Surfaces(np.empty(0), np.empty((0, 2)), np.empty((0, 2)))


def depth_surfaces(
    depth_mm: np.ndarray, bin_m: float = DEFAULT_BIN_M, min_share: float = DEFAULT_MIN_SHARE
) -> Surfaces:
    """The horizontal planes of a depth image (H, W) in mm, 0 = no reading (module docstring)."""
    depth_mm = np.asarray(depth_mm, dtype=np.float64)
    if depth_mm.ndim != 2:
        raise ValueError(f"depth image must be two-dimensional (rows, columns), got shape {depth_mm.shape}")
    v, u = np.nonzero(depth_mm > 0)
    if not len(v):
        return no_surfaces()
    points = openni_mm_to_canonical(pixel_to_openni_mm(u, v, depth_mm[v, u]))
    low = points[:, 2].min()
    bins = np.floor((points[:, 2] - low) / bin_m).astype(np.int64)
    counts = np.bincount(bins)
    padded = np.r_[0, counts, 0]
    peaks = np.flatnonzero((counts >= min_share * len(points)) & (counts > padded[:-2]) & (counts >= padded[2:]))
    heights, lower, upper = [], [], []
    for b in peaks:
        on = points[bins == b]
        heights.append(float(np.median(on[:, 2])))
        lower.append(np.percentile(on[:, :2], 5, axis=0))
        upper.append(np.percentile(on[:, :2], 95, axis=0))
    if not heights:
        return no_surfaces()
    return Surfaces(np.array(heights), np.array(lower), np.array(upper))


def resting_surfaces(
    frames: FrameQuantities,
    until: int,
    contact_m: float,
    still_m: float = DEFAULT_STILL_M,
    merge_m: float = DEFAULT_MERGE_M,
    pad_m: float = DEFAULT_PAD_M,
) -> Surfaces:
    """The surfaces under objects seen resting at positions 0..until of `frames` (module docstring)."""
    centroids = frames.centroids[: until + 1]
    if centroids.shape[0] < 2 or not frames.n_objects:
        return no_surfaces()
    hands = frames.joints[: until + 1][:, list(HANDS)]  # (N, 2, 3)
    near = np.linalg.norm(centroids[:, :, None] - hands[:, None], axis=-1).min(axis=2) <= contact_m
    step = np.linalg.norm(np.diff(centroids, axis=0), axis=-1)  # (N - 1, K)
    observed = ~frames.centroid_imputed[: until + 1]
    resting = observed[1:] & observed[:-1] & (step < still_m) & ~near[1:]
    at = centroids[1:][resting]  # (R, 3)
    if not len(at):
        return no_surfaces()
    at = at[np.argsort(at[:, 2], kind="stable")]
    groups = np.split(at, np.flatnonzero(np.diff(at[:, 2]) > merge_m) + 1)
    return Surfaces(
        np.array([float(np.median(g[:, 2])) for g in groups]),
        np.array([g[:, :2].min(axis=0) - pad_m for g in groups]),
        np.array([g[:, :2].max(axis=0) + pad_m for g in groups]),
    )


def observed_surfaces(
    frames: FrameQuantities, until: int, contact_m: float, first_depth_mm: np.ndarray | None = None
) -> Surfaces:
    """The support surfaces known at position `until`: the first depth frame's planes when there
    is a depth frame with a plane, else the resting heights seen so far."""
    if first_depth_mm is not None:
        planes = depth_surfaces(first_depth_mm)
        if planes.n_surfaces:
            return planes
    return resting_surfaces(frames, until, contact_m)
