"""Depth images of a simulated video: 640 x 480 millimetres, 0 where the sensor sees nothing.

The scene is ray-cast through each pixel with CAD-120's own intrinsics (stages.geometry), so that
lifting a pixel with `pixel_to_openni_mm` lands on the rendered surface. The sensor model: no
return beyond the range limit, depth quantised as the Kinect's disparity is (steps growing with
the square of the depth), and pixels missing along depth edges.

What costs time is drawn only where and when it changes. The static room (floor, walls, table,
microwave body) and every object lying still for a while form a layer, converted to sensor
values once; each frame draws only the person (capsules along the bones, a sphere for the head
and hands) and the objects or door that move, each inside the image window its bounding box
projects to, and converts only the rectangle around those. Which edge pixels go missing is a
hash of (video seed, frame, pixel), so it does not depend on how the frame was composed.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from schemas.vocab import JOINT_INDEX
from stages.geometry import CX, CY, FX, FY, IMAGE_HEIGHT, IMAGE_WIDTH

from .config import SimulationConfig
from .video import SimulatedVideo

MIN_RANGE_MM = 450.0
EDGE_JUMP_MM = 40.0  # a depth step larger than this plus the quantisation step is an edge
# An object whose pose stays the same for at least this many frames is drawn into the layer
# (rebuilding the layer costs about as much as drawing a small object this many times).
MIN_REST_FRAMES = 30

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
_CUBE = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
_MASK64 = (1 << 64) - 1


@functools.cache
def pixel_rays() -> np.ndarray:
    """(3, 480, 640) float32 unit ray directions through the pixels (camera frame), one plane
    per axis: a window of them times a few vectors (one matrix product) gives contiguous planes,
    on which the hit tests run fastest. Computed once per process, read-only."""
    u = np.arange(IMAGE_WIDTH, dtype=np.float64)
    v = np.arange(IMAGE_HEIGHT, dtype=np.float64)
    x = np.broadcast_to((u - CX) / FX, (IMAGE_HEIGHT, IMAGE_WIDTH))
    y = np.broadcast_to(((CY - v) / FY)[:, None], (IMAGE_HEIGHT, IMAGE_WIDTH))
    d = np.stack([x, y, np.ones_like(x)])
    rays = (d / np.linalg.norm(d, axis=0)).astype(np.float32)
    rays.flags.writeable = False
    return rays


def corner_windows(corners: np.ndarray) -> np.ndarray:
    """(..., 5) image windows (row0, row1, col0, col1, in_front) covering the projections of the
    points corners (..., M, 3): empty when row0 >= row1 or col0 >= col1, the whole image with
    in_front 0 when a point is (nearly) at or behind the camera."""
    z = corners[..., 2]
    near = np.any(z < 50.0, axis=-1)
    z = np.where(z < 50.0, 50.0, z)
    u = corners[..., 0] * FX / z + CX
    v = CY - corners[..., 1] * FY / z
    c0 = np.clip(np.floor(u.min(-1)), 0, IMAGE_WIDTH)
    c1 = np.clip(np.ceil(u.max(-1)) + 1, 0, IMAGE_WIDTH)
    r0 = np.clip(np.floor(v.min(-1)), 0, IMAGE_HEIGHT)
    r1 = np.clip(np.ceil(v.max(-1)) + 1, 0, IMAGE_HEIGHT)
    win = np.stack([r0, r1, c0, c1, np.ones_like(r0)], -1).astype(np.int64)
    win[near] = (0, IMAGE_HEIGHT, 0, IMAGE_WIDTH, 0)
    return win


def box_corners(centres: np.ndarray, rotations: np.ndarray, half: np.ndarray) -> np.ndarray:
    """(..., 8, 3) corners of oriented boxes: centres (..., 3), rotations (..., 3, 3), half (3,)."""
    return centres[..., None, :] + np.einsum("...ij,cj->...ci", rotations, _CUBE * half)


def _sphere_hit(rays: np.ndarray, c: np.ndarray, cc: float) -> np.ndarray:
    """Ray distance to a sphere (rays (3, ...) unit directions; c the centre as float32,
    cc = |c|^2 - radius^2), NaN for a miss."""
    b = (c @ rays.reshape(3, -1)).reshape(rays.shape[1:])
    h = b * b
    h -= cc
    np.sqrt(h, out=h)
    b -= h
    return b


def _capsule_hit(rays: np.ndarray, an_axis: np.ndarray, length: float, an: float, qc: float, cc: float) -> np.ndarray:
    """Ray distance to a capsule, NaN for a miss: the cylinder from a along the unit axis n of
    the length, with spherical caps. an_axis: (2, 3) float32 rows a and n; an = a . n;
    qc = |a|^2 - an^2 - radius^2; cc = |a|^2 - radius^2.

    The ray enters the infinite cylinder at axial coordinate y; clamped to the segment, y gives
    the point c of the axis whose sphere the ray enters where it enters the capsule (on the
    body that sphere touches the cylinder there; beyond an end it is that end's cap), so one
    sphere test finishes the job. Written in place, as this is the renderer's inner loop."""
    ra, s = (an_axis @ rays.reshape(3, -1)).reshape(2, *rays.shape[1:])  # ray . a, cosine ray-axis
    qa = s * s
    np.subtract(1.0, qa, out=qa)
    qb = s * an
    np.subtract(ra, qb, out=qb)
    h = qa * qc
    y = qb * qb
    np.subtract(y, h, out=h)
    np.sqrt(h, out=h)
    np.subtract(qb, h, out=y)
    y /= qa
    y *= s
    y -= an  # axial coordinate of the cylinder entry
    np.maximum(y, 0.0, out=y)
    np.minimum(y, length, out=y)
    rc = np.multiply(s, y, out=s)
    rc += ra  # ray . c
    c2 = np.add(y, 2.0 * an, out=qa)
    c2 *= y
    c2 += cc  # |c|^2 - radius^2
    np.multiply(rc, rc, out=h)
    np.subtract(h, c2, out=c2)
    np.sqrt(c2, out=c2)
    rc -= c2
    return rc


def _box_hit(rays: np.ndarray, centre: np.ndarray, rotation: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Ray distance to an oriented box (slab test in the box's frame), NaN for a miss."""
    o = -(centre @ rotation)  # the camera in box coordinates
    inv = np.reciprocal((rotation.T.astype(np.float32) @ rays.reshape(3, -1)).reshape(rays.shape))
    slabs = [(inv[i] * float(-half[i] - o[i]), inv[i] * float(half[i] - o[i])) for i in range(3)]
    tmin, tmax = np.fmin(*slabs[0]), np.fmax(*slabs[0])
    for t1, t2 in slabs[1:]:
        np.fmax(tmin, np.fmin(t1, t2), out=tmin)
        np.fmin(tmax, np.fmax(t1, t2), out=tmax)
    tmin[tmax < tmin] = np.nan
    return tmin


def _draw(t: np.ndarray, hit: np.ndarray, in_front: bool) -> None:
    """t = min(t, hit) where hit is a hit: not NaN, and positive unless the primitive lies wholly
    in front of the camera (then every hit is)."""
    if in_front:
        np.fmin(t, hit, out=t)
    else:
        np.fmin(t, hit, out=t, where=hit > 0)


@dataclass
class _Layer:
    """The static room plus the objects at rest: ray distances, sensor depth (also in the byte
    order last asked for) and edge pixels."""

    key: int
    t: np.ndarray
    depth: np.ndarray
    edge_rows: np.ndarray
    edge_cols: np.ndarray
    depth_as: np.ndarray | None = None

    def depth_in(self, dtype: np.dtype) -> np.ndarray:
        if self.depth_as is None or self.depth_as.dtype != dtype:
            self.depth_as = self.depth.astype(dtype)
        return self.depth_as


class DepthRenderer:
    """Renders the frames of one video; build it once per video (it caches the static scene and
    every frame's geometry, and renders fastest frame after frame)."""

    def __init__(self, video: SimulatedVideo, config: SimulationConfig | None = None):
        self.video = video
        self.config = config or SimulationConfig()
        if not 0 < self.config.depth_max_range_mm < 32768:
            raise ValueError(f"depth_max_range_mm must lie in (0, 32768) mm, got {self.config.depth_max_range_mm}")
        self.rays = pixel_rays()
        scene, cam = video.scene, video.scene.camera
        t = np.full((IMAGE_HEIGHT, IMAGE_WIDTH), np.inf, dtype=np.float32)
        for normal, point in (
            (np.array([0.0, 1.0, 0.0]), np.zeros(3)),
            (np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, scene.back_wall_z])),
            (np.array([1.0, 0.0, 0.0]), np.array([scene.side_wall_x, 0.0, 0.0])),
        ):
            n_cam = (normal @ cam.rotation).astype(np.float32)
            dist = float(n_cam @ cam.room_to_camera(point))
            with np.errstate(divide="ignore"):
                tp = dist / np.tensordot(n_cam, self.rays, 1)
            t = np.minimum(t, np.where(tp > 0, tp, np.inf))
        for box in scene.static_boxes():
            centre, rotation = cam.room_to_camera(box.centre), cam.rotation_to_camera(box.rotation)
            self._draw_box(t, centre, rotation, box.half, corner_windows(box_corners(centre, rotation, box.half)))
        self.static_t = t
        self._set_sensor_tables()
        self._prepare_person(video)
        self._prepare_bodies(video, scene, cam)
        state = np.random.SeedSequence(list(video.seed) + [5381]).generate_state(1, np.uint64)
        self._dropout_seed = int(state[0])
        self._layer: _Layer | None = None

    def _set_sensor_tables(self) -> None:
        """Per pixel, what turns a ray distance into disparity (or depth), and its valid range."""
        cfg = self.config
        q = cfg.depth_quantisation
        ray_z = self.rays[2]
        if q > 0:
            k = 1.0 / q  # disparity constant: steps of depth^2 / k mm
            self._depth_factor = (k / ray_z).astype(np.float32)  # disparity = this / ray distance
            self._depth_range = (k / cfg.depth_max_range_mm, k / MIN_RANGE_MM)
        else:
            self._depth_factor = ray_z  # depth = this * ray distance
            self._depth_range = (MIN_RANGE_MM, cfg.depth_max_range_mm)

    def _prepare_person(self, video: SimulatedVideo) -> None:
        """Every frame's capsules: image windows, and the parameters of their hit tests."""
        j = video.true_joints_mm
        joints = {name: j[:, i] for name, i in JOINT_INDEX.items()}
        joints["HIP_CENTRE"] = (joints["LEFT_HIP"] + joints["RIGHT_HIP"]) / 2
        radius = np.array([r for _, _, r in BODY_CAPSULES]) * (video.height_mm / 1750.0)
        a = np.stack([joints[a] for a, _, _ in BODY_CAPSULES], 1)  # (N, C, 3)
        b = np.stack([joints[b] for _, b, _ in BODY_CAPSULES], 1)
        pad = radius[None, :, None, None, None] * _CUBE
        ends = np.stack([a, b], 2)[:, :, :, None, :] + pad  # (N, C, 2, 8, 3)
        self.capsule_windows = corner_windows(ends.reshape(len(j), len(BODY_CAPSULES), 16, 3))
        length = np.linalg.norm(b - a, axis=-1)
        sphere = length < 1e-3
        axis = (b - a) / np.where(sphere, 1.0, length)[..., None]
        an = np.sum(a * axis, -1)
        cc = np.sum(a * a, -1) - radius**2
        # Per frame and capsule: length (0 for a sphere), a . n, qc, cc; and the rows a, n.
        self.capsule_terms = np.stack([np.where(sphere, 0.0, length), an, cc - an * an, cc], -1)
        self.capsule_vectors = np.stack([a, axis], -2).astype(np.float32)  # (N, C, 2, 3)

    def _prepare_bodies(self, video: SimulatedVideo, scene, cam) -> None:
        """The boxes that can move: every object but the microwave, and the microwave's door;
        per frame, which of them rest (and so belong to the layer) and the layer's key."""
        n = video.n_frames
        centres, rotations, halves = [], [], []
        for k, kind in enumerate(video.object_types):
            if kind != "microwave":
                centres.append(video.true_object_centroids_mm[:, k])
                rotations.append(video.object_rotations[:, k])
                halves.append(video.object_sizes_mm[k] / 2)
        if scene.microwave is not None:
            c, r, half = scene.microwave.door_boxes(video.door_angle)
            centres.append(cam.room_to_camera(c))
            rotations.append(cam.rotation_to_camera(r))
            halves.append(half)
        self.body_centres, self.body_rotations, self.body_halves = centres, rotations, halves
        self.body_windows = [corner_windows(box_corners(c, r, h)) for c, r, h in zip(centres, rotations, halves)]
        # Resting: within a run of at least MIN_REST_FRAMES frames of exactly the same pose.
        runs = np.zeros((n, len(centres)), np.int64)
        self.body_resting = np.zeros((n, len(centres)), bool)
        for i, (c, r) in enumerate(zip(centres, rotations)):
            same = np.all(c[1:] == c[:-1], -1) & np.all(r[1:] == r[:-1], (-1, -2))
            runs[:, i] = np.concatenate([[0], np.cumsum(~same)])
            self.body_resting[:, i] = np.bincount(runs[:, i])[runs[:, i]] >= MIN_REST_FRAMES
        # Frames share a layer key exactly when the same bodies rest in the same runs.
        keyed = np.where(self.body_resting, runs, -1)
        self.layer_key = np.unique(keyed, axis=0, return_inverse=True)[1].reshape(n)

    def _draw_box(self, t: np.ndarray, centre, rotation, half, win, origin: tuple[int, int] = (0, 0)) -> None:
        r0, r1, c0, c1, in_front = (int(x) for x in win)
        if r0 >= r1 or c0 >= c1:
            return
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            hit = _box_hit(self.rays[:, r0:r1, c0:c1], centre, rotation, half)
        _draw(t[r0 - origin[0] : r1 - origin[0], c0 - origin[1] : c1 - origin[1]], hit, bool(in_front))

    def _sensor_depth(self, t: np.ndarray, rows: slice, cols: slice) -> np.ndarray:
        """Ray distances of the image part (rows, cols) to the sensor's millimetres (uint16)."""
        lo, hi = self._depth_range
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if self.config.depth_quantisation > 0:
                m = self._depth_factor[rows, cols] / t  # disparity
            else:
                m = self._depth_factor[rows, cols] * t  # depth
            invalid = m < lo
            invalid |= m > hi
            if self.config.depth_quantisation > 0:
                np.rint(m, out=m)
                np.divide(1.0 / self.config.depth_quantisation, m, out=m)
            np.rint(m, out=m)
            m[invalid] = 0
            return m.astype(np.uint16)

    def _depth_edges(self, depth: np.ndarray) -> np.ndarray:
        """Pixels next to a depth step larger than the quantisation step there (or a hole)."""
        z = depth.view(np.int16)  # millimetres < 32768
        threshold = depth.astype(np.float32)
        threshold *= threshold
        threshold *= 2.5 * self.config.depth_quantisation
        threshold += EDGE_JUMP_MM
        # An integer step exceeds the threshold exactly when it exceeds the threshold's floor.
        threshold = threshold.astype(np.int16)
        edge = np.zeros(depth.shape, dtype=bool)
        dx = np.abs(z[:, 1:] - z[:, :-1]) > threshold[:, 1:]
        dy = np.abs(z[1:] - z[:-1]) > threshold[1:]
        edge[:, 1:] |= dx
        edge[:, :-1] |= dx
        edge[1:] |= dy
        edge[:-1] |= dy
        return edge

    def _layer_for(self, f: int) -> _Layer:
        key = int(self.layer_key[f])
        if self._layer is None or self._layer.key != key:
            t = self.static_t.copy()
            for i in np.flatnonzero(self.body_resting[f]):
                self._draw_box(
                    t, self.body_centres[i][f], self.body_rotations[i][f], self.body_halves[i], self.body_windows[i][f]
                )
            depth = self._sensor_depth(t, slice(0, IMAGE_HEIGHT), slice(0, IMAGE_WIDTH))
            edges = np.flatnonzero(self._depth_edges(depth))
            rows, cols = edges // IMAGE_WIDTH, edges % IMAGE_WIDTH
            self._layer = _Layer(key, t, depth, rows, cols)
        return self._layer

    def render_into(self, f: int, out: np.ndarray) -> None:
        """Write the depth image (uint16 millimetres) of frame index f (0-based) into out, any
        (480, 640) array of 16-bit unsigned integers (either byte order, any strides)."""
        layer = self._layer_for(f)
        capsules = [(i, w) for i, w in enumerate(self.capsule_windows[f].tolist()) if w[0] < w[1] and w[2] < w[3]]
        moving = [(int(i), self.body_windows[i][f].tolist()) for i in np.flatnonzero(~self.body_resting[f])]
        moving = [(i, w) for i, w in moving if w[0] < w[1] and w[2] < w[3]]
        windows = [w for _, w in capsules + moving]
        out[...] = layer.depth_in(out.dtype)
        rows, cols = layer.edge_rows, layer.edge_cols
        if windows:
            # The rectangle the moving parts cover, grown by two pixels so that edges along its
            # border are found; edges inside it less its outer ring (where the layer's edges
            # still hold unless the ring lies on the image border) are found anew.
            r0, r1 = max(min(w[0] for w in windows) - 2, 0), min(max(w[1] for w in windows) + 2, IMAGE_HEIGHT)
            c0, c1 = max(min(w[2] for w in windows) - 2, 0), min(max(w[3] for w in windows) + 2, IMAGE_WIDTH)
            t = layer.t[r0:r1, c0:c1].copy()
            terms, vectors = self.capsule_terms[f].tolist(), self.capsule_vectors[f]
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                for i, (w0, w1, v0, v1, in_front) in capsules:
                    rays = self.rays[:, w0:w1, v0:v1]
                    length, an, qc, cc = terms[i]
                    if length == 0.0:
                        hit = _sphere_hit(rays, vectors[i, 0], cc)
                    else:
                        hit = _capsule_hit(rays, vectors[i], length, an, qc, cc)
                    _draw(t[w0 - r0 : w1 - r0, v0 - c0 : v1 - c0], hit, bool(in_front))
            for k, win in moving:
                c, rot = self.body_centres[k][f], self.body_rotations[k][f]
                self._draw_box(t, c, rot, self.body_halves[k], win, (r0, c0))
            depth = self._sensor_depth(t, slice(r0, r1), slice(c0, c1))
            out[r0:r1, c0:c1] = depth
            i0, i1 = r0 + (r0 > 0), r1 - (r1 < IMAGE_HEIGHT)
            j0, j1 = c0 + (c0 > 0), c1 - (c1 < IMAGE_WIDTH)
            edges = self._depth_edges(depth)
            edges[: i0 - r0], edges[i1 - r0 :], edges[:, : j0 - c0], edges[:, j1 - c0 :] = False, False, False, False
            new = np.flatnonzero(edges)
            outside = (rows < i0) | (rows >= i1) | (cols < j0) | (cols >= j1)
            rows = np.concatenate([rows[outside], new // (c1 - c0) + r0])
            cols = np.concatenate([cols[outside], new % (c1 - c0) + c0])
        p = self.config.depth_edge_dropout
        if p > 0:
            drop = _uniform(self._dropout_seed, f, rows * IMAGE_WIDTH + cols) < p
            out[rows[drop], cols[drop]] = 0

    def render(self, f: int) -> np.ndarray:
        """Depth image (480, 640) uint16 millimetres of frame index f (0-based)."""
        out = np.empty((IMAGE_HEIGHT, IMAGE_WIDTH), np.uint16)
        self.render_into(f, out)
        return out


def _uniform(seed: int, frame: int, pixels: np.ndarray) -> np.ndarray:
    """A uniform [0, 1) number per pixel index, a hash (splitmix64) of (seed, frame, pixel)."""
    key = (seed ^ ((frame + 1) * 0xD1B54A32D192ED03)) & _MASK64
    x = pixels.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(key)
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return (x >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))


def render_depth(video: SimulatedVideo, frame_index: int, config: SimulationConfig | None = None) -> np.ndarray:
    """Depth image (480, 640) uint16 mm of one frame (0-based). For many frames of a video build
    one `DepthRenderer` instead: it renders the static scene only once."""
    return DepthRenderer(video, config).render(frame_index)
