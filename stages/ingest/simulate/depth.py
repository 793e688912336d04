"""Depth images of a simulated video: 640 x 480 millimetres, 0 where the sensor sees nothing.

The scene is ray-cast through each pixel with CAD-120's own intrinsics (stages.geometry), so that
lifting a pixel with `pixel_to_openni_mm` lands on the rendered surface. The static part (floor,
walls, table, microwave body) is rendered once per video; per frame only the person (capsules
along the bones, a sphere for the head), the objects (oriented boxes) and the microwave door are
drawn, each inside the image window its bounding box projects to. The sensor model: no return
beyond the range limit, depth quantised as the Kinect's disparity is (steps growing with the
square of the depth), and pixels missing along depth edges.
"""

from __future__ import annotations

import numpy as np

from schemas.vocab import JOINT_INDEX
from stages.geometry import CX, CY, FX, FY, IMAGE_HEIGHT, IMAGE_WIDTH

from .config import SimulationConfig
from .scene import Box
from .video import SimulatedVideo

MIN_RANGE_MM = 450.0
EDGE_JUMP_MM = 40.0  # a depth step larger than this plus the quantisation step is an edge

_J = JOINT_INDEX
# Body capsules: (joint a, joint b, radius mm for a 1.75 m person); a == b is a sphere.
BODY_CAPSULES: tuple[tuple[str, str, float], ...] = (
    ("HEAD", "HEAD", 95.0),
    ("NECK", "HEAD", 45.0),
    ("NECK", "TORSO", 115.0),
    ("TORSO", "HIP_CENTRE", 120.0),
    ("LEFT_SHOULDER", "RIGHT_SHOULDER", 55.0),
    ("LEFT_HIP", "RIGHT_HIP", 80.0),
    ("LEFT_SHOULDER", "LEFT_ELBOW", 45.0),
    ("LEFT_ELBOW", "LEFT_HAND", 35.0),
    ("LEFT_HAND", "LEFT_HAND", 40.0),
    ("RIGHT_SHOULDER", "RIGHT_ELBOW", 45.0),
    ("RIGHT_ELBOW", "RIGHT_HAND", 35.0),
    ("RIGHT_HAND", "RIGHT_HAND", 40.0),
    ("LEFT_HIP", "LEFT_KNEE", 70.0),
    ("LEFT_KNEE", "LEFT_FOOT", 50.0),
    ("RIGHT_HIP", "RIGHT_KNEE", 70.0),
    ("RIGHT_KNEE", "RIGHT_FOOT", 50.0),
)


def pixel_rays() -> np.ndarray:
    """(480, 640, 3) float32 unit ray directions through the pixels (camera frame)."""
    u = np.arange(IMAGE_WIDTH, dtype=np.float64)
    v = np.arange(IMAGE_HEIGHT, dtype=np.float64)
    x = np.broadcast_to((u - CX) / FX, (IMAGE_HEIGHT, IMAGE_WIDTH))
    y = np.broadcast_to(((CY - v) / FY)[:, None], (IMAGE_HEIGHT, IMAGE_WIDTH))
    d = np.stack([x, y, np.ones_like(x)], -1)
    return (d / np.linalg.norm(d, axis=-1, keepdims=True)).astype(np.float32)


def _window(points: np.ndarray, pad: float) -> tuple[slice, slice] | None:
    """Image rows and columns covering the projection of points (m, 3) grown by `pad` mm."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    corners = (points[:, None, :] + signs * pad).reshape(-1, 3)
    z = corners[:, 2]
    if np.any(z < 50.0):
        return slice(0, IMAGE_HEIGHT), slice(0, IMAGE_WIDTH)
    u = corners[:, 0] * FX / z + CX
    v = CY - corners[:, 1] * FY / z
    c0, c1 = int(max(np.floor(u.min()), 0)), int(min(np.ceil(u.max()) + 1, IMAGE_WIDTH))
    r0, r1 = int(max(np.floor(v.min()), 0)), int(min(np.ceil(v.max()) + 1, IMAGE_HEIGHT))
    if c0 >= c1 or r0 >= r1:
        return None
    return slice(r0, r1), slice(c0, c1)


def _hit_sphere(rays: np.ndarray, centre: np.ndarray, r: float) -> np.ndarray:
    b = rays @ centre.astype(np.float32)
    h = b * b - (float(centre @ centre) - r * r)
    with np.errstate(invalid="ignore"):
        t = b - np.sqrt(h)
    return np.where((h >= 0) & (t > 0), t, np.inf)


def _hit_capsule(rays: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """Ray distance to a capsule (cylinder a-b of radius r with spherical caps), inf for a miss."""
    t = np.minimum(_hit_sphere(rays, a, r), _hit_sphere(rays, b, r))
    ba = (b - a).astype(np.float32)
    baba = float(ba @ ba)
    if baba < 1e-6:
        return t
    oa = -a.astype(np.float32)
    bard = rays @ ba
    rdoa = rays @ oa
    baoa = float(ba @ oa)
    qa = baba - bard * bard
    qb = baba * rdoa - baoa * bard
    qc = baba * float(oa @ oa) - baoa * baoa - r * r * baba
    h = qb * qb - qa * qc
    with np.errstate(invalid="ignore", divide="ignore"):
        tc = (-qb - np.sqrt(h)) / qa
    y = baoa + tc * bard
    ok = (h >= 0) & (qa > 1e-6) & (tc > 0) & (y > 0) & (y < baba)
    return np.minimum(t, np.where(ok, tc, np.inf))


def _hit_box(rays: np.ndarray, centre: np.ndarray, rotation: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Ray distance to an oriented box (slab test in the box's frame), inf for a miss."""
    o = (-(centre @ rotation)).astype(np.float32)  # camera origin in box coordinates
    d = rays @ rotation.astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (-half.astype(np.float32) - o) * inv
        t2 = (half.astype(np.float32) - o) * inv
    tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
    return np.where((tmax >= tmin) & (tmin > 0), tmin, np.inf)


def _box_corners(centre: np.ndarray, rotation: np.ndarray, half: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return centre + (signs * half) @ rotation.T


class DepthRenderer:
    """Renders the frames of one video; build it once per video (it caches the static scene)."""

    def __init__(self, video: SimulatedVideo, config: SimulationConfig | None = None):
        self.video = video
        self.config = config or SimulationConfig()
        self.rays = pixel_rays()
        scene, cam = video.scene, video.scene.camera
        self.camera = cam
        t = np.full((IMAGE_HEIGHT, IMAGE_WIDTH), np.inf, dtype=np.float32)
        for normal, point in (
            (np.array([0.0, 1.0, 0.0]), np.zeros(3)),
            (np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, scene.back_wall_z])),
            (np.array([1.0, 0.0, 0.0]), np.array([scene.side_wall_x, 0.0, 0.0])),
        ):
            n_cam = (normal @ cam.rotation).astype(np.float32)
            dist = float(n_cam @ cam.room_to_camera(point))
            with np.errstate(divide="ignore"):
                tp = dist / (self.rays @ n_cam)
            t = np.minimum(t, np.where(tp > 0, tp, np.inf))
        for box in scene.static_boxes():
            self._draw_box(t, self._to_camera(box))
        self.background = t
        self.background_depth = self._sensor_depth(t, self.rays[..., 2])
        self.background_edges = _depth_edges(self.background_depth, self.config.depth_quantisation)
        self.background_edge_pixels = np.nonzero(self.background_edges)
        self.scale = video.height_mm / 1750.0
        self.microwave_index = video.object_types.index("microwave") if "microwave" in video.object_types else None
        if scene.microwave is not None:
            c, r, self.door_half = scene.microwave.door_boxes(video.door_angle)
            self.door_centres = cam.room_to_camera(c)
            self.door_rotations = cam.rotation_to_camera(r)

    def _to_camera(self, box: Box) -> Box:
        return Box(self.camera.room_to_camera(box.centre), self.camera.rotation_to_camera(box.rotation), box.half)

    def _draw_box(self, t: np.ndarray, box: Box) -> tuple[slice, slice] | None:
        win = _window(_box_corners(box.centre, box.rotation, box.half), 0.0)
        if win is not None:
            t[win] = np.minimum(t[win], _hit_box(self.rays[win], box.centre, box.rotation, box.half))
        return win

    def _draw_capsule(self, t: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> tuple[slice, slice] | None:
        win = _window(np.stack([a, b]), r)
        if win is not None:
            rays = self.rays[win]
            hit = _hit_sphere(rays, a, r) if a is b else _hit_capsule(rays, a, b, r)
            t[win] = np.minimum(t[win], hit)
        return win

    def _sensor_depth(self, t: np.ndarray, ray_z: np.ndarray) -> np.ndarray:
        """Ray distances to the sensor's millimetres: range limits and disparity quantisation."""
        cfg = self.config
        z = t * ray_z
        valid = np.isfinite(z) & (z >= MIN_RANGE_MM) & (z <= cfg.depth_max_range_mm)
        z = np.where(valid, z, 0.0)
        if cfg.depth_quantisation > 0:
            k = 1.0 / cfg.depth_quantisation  # disparity constant: steps of depth^2 / k mm
            z = np.where(valid, k / np.maximum(np.round(k / np.maximum(z, 1.0)), 1.0), 0.0)
        return np.round(z).astype(np.uint16)

    def ray_distances(self, f: int) -> tuple[np.ndarray, tuple[slice, slice] | None]:
        """(480, 640) float32 distance along each pixel's ray to the first surface (inf: none), and
        the image rectangle that differs from the static background (None: nothing drawn)."""
        v = self.video
        t = self.background.copy()
        j = v.true_joints_mm[f]
        points = {name: j[i] for name, i in _J.items()}
        points["HIP_CENTRE"] = (j[_J["LEFT_HIP"]] + j[_J["RIGHT_HIP"]]) / 2
        windows = [self._draw_capsule(t, points[a], points[b], r * self.scale) for a, b, r in BODY_CAPSULES]
        for k in range(len(v.object_types)):
            if k != self.microwave_index:
                box = Box(v.true_object_centroids_mm[f, k], v.object_rotations[f, k], v.object_sizes_mm[k] / 2)
                windows.append(self._draw_box(t, box))
        if self.microwave_index is not None:
            windows.append(self._draw_box(t, Box(self.door_centres[f], self.door_rotations[f], self.door_half)))
        drawn = [w for w in windows if w is not None]
        if not drawn:
            return t, None
        rect = (
            slice(min(w[0].start for w in drawn), max(w[0].stop for w in drawn)),
            slice(min(w[1].start for w in drawn), max(w[1].stop for w in drawn)),
        )
        return t, rect

    def render(self, f: int) -> np.ndarray:
        """Depth image (480, 640) uint16 millimetres of frame index f (0-based).

        Only the rectangle the dynamic parts cover (grown by two pixels, so that edges along its
        border are found) is converted to sensor values; the rest is the precomputed background."""
        cfg = self.config
        t, rect = self.ray_distances(f)
        depth = self.background_depth.copy()
        rows, cols = self.background_edge_pixels
        if rect is not None:
            r0, r1 = max(rect[0].start - 2, 0), min(rect[0].stop + 2, IMAGE_HEIGHT)
            c0, c1 = max(rect[1].start - 2, 0), min(rect[1].stop + 2, IMAGE_WIDTH)
            depth[r0:r1, c0:c1] = self._sensor_depth(t[r0:r1, c0:c1], self.rays[r0:r1, c0:c1, 2])
            # Edge pixels inside the grown rectangle (less its outer ring, where the background's
            # edges still hold unless the ring lies on the image border) are found anew.
            i0, i1 = r0 + (r0 > 0), r1 - (r1 < IMAGE_HEIGHT)
            j0, j1 = c0 + (c0 > 0), c1 - (c1 < IMAGE_WIDTH)
            sub = _depth_edges(depth[r0:r1, c0:c1], cfg.depth_quantisation)[i0 - r0 : i1 - r0, j0 - c0 : j1 - c0]
            outside = ~((rows >= i0) & (rows < i1) & (cols >= j0) & (cols < j1))
            sr, sc = np.nonzero(sub)
            rows = np.concatenate([rows[outside], sr + i0])
            cols = np.concatenate([cols[outside], sc + j0])
        if cfg.depth_edge_dropout > 0:
            rng = np.random.default_rng(list(self.video.seed) + [f, 5381])
            drop = rng.random(len(rows)) < cfg.depth_edge_dropout
            depth[rows[drop], cols[drop]] = 0
        return depth


def _depth_edges(depth: np.ndarray, quantisation: float) -> np.ndarray:
    """Pixels next to a depth step larger than the quantisation step there (or a hole)."""
    z = depth.astype(np.float32)
    threshold = EDGE_JUMP_MM + 2.5 * quantisation * z * z
    edge = np.zeros(depth.shape, dtype=bool)
    dx = np.abs(np.diff(z, axis=1)) > threshold[:, 1:]
    dy = np.abs(np.diff(z, axis=0)) > threshold[1:]
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:] |= dy
    edge[:-1] |= dy
    return edge


def render_depth(video: SimulatedVideo, frame_index: int, config: SimulationConfig | None = None) -> np.ndarray:
    """Depth image (480, 640) uint16 mm of one frame (0-based). For many frames of a video build
    one `DepthRenderer` instead: it renders the static scene only once."""
    return DepthRenderer(video, config).render(frame_index)
