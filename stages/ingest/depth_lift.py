"""Objects from 2D boxes to 3D: the depth image inside each box, back-projected.

CAD-120 gives objects only as tracker boxes; their 3D position comes from the depth image. A box
also holds background (table, wall, the person, a microwave door at its side), and the table the
object stands on touches it, so a nearest-surface cluster over the whole box often swallows the
table or picks an occluder at the box's edge. The object is therefore taken to be the surface in
the middle of the box: starting from the median depth of the box's central quarter, the depths
present in the box that follow one another without a gap wider than SURFACE_GAP_MM, no farther
than SURFACE_REACH_MM from it. A fixed band around the middle depth (as before) cut flat objects
(plate, book, cloth, remote) held level: their top face, seen obliquely, runs 20-30 cm back from
the front edge, and the hand holding them hides its middle, so the band kept only the front part.
The camera sees only the object's near side: the centroid is its front (a low depth quantile)
pushed back along the viewing ray by half the object's depth. Objects are held the way they
stand, so their horizontal cross-section is about as deep as it is wide (cups, cartons, bowls
and plates are round or square, books and cloths nearly so). A flat object (`flat_objects`: its
tracked boxes are wider than tall in most of the video) is therefore as deep as its visible
width, or as the depth span of its visible top face when that is larger (a book seen along its
length); a plate or bowl near eye height shows only its rim, whose depth says nothing of the
plate behind it. An elongated flat object (the remote: TYPICAL_FOOTPRINT_MM, from the types of
activityLabel.txt) is as deep as the other side of its footprint from the one it shows
(`footprint_depth`), or as its top face's depth span when that is larger: a remote held
broadside at eye height shows its long front face only, a thin bar like a plate's rim, and is
5 cm deep, not 18. An upright object is as deep as the smaller of its visible width and height:
that stays right when it tilts to pour (a carton on its side is as deep as it is thick), and
its own depth span is not used, because a forearm sloping away behind it fills the depths
between them without a gap.

An occluder is not the object: when the depth at the box's middle continues beyond the box on at
least three sides (`surrounds_the_box`), that surface is larger than the object and in front of
it (a cloth wiping inside the microwave is hidden behind its front wall), and the object gets no
centroid (NaN, FLAG_CENTROID unset) rather than the wall's. An object that shows stands out from
what lies behind it. Hidden spells are not filled here: interpolating between lifted neighbours
put almost no hidden held frame within 5 cm (objects are hidden for long, while inside the
microwave), and the features step already carries the last known centroid forward and marks it
imputed.

The flat and occluder rules were chosen on one simulated corpus of bench/held_objects.py; three
others checked them and led to the remote's footprint and to dropping the book's. Held objects
within 5 cm of the hand, per object type and corpus, before and after each rule:
bench/RESULTS.md, "bench/held_objects.py" (simulated). The footprints are typical sizes, close
to the simulator's objects (which vary by +-12%), so on real objects they are a rougher prior
than those figures suggest. All values in OpenNI millimetres here; the caller converts.

Depth comes from Depth_<f>.png or, without them, from the huge `<video_id>_rgbd.txt` raw text
(millimetres by definition). The PNG scale (millimetres per unit) is not settled for CAD-120, so
it is a parameter; since a lifted point scales linearly with it, `check_depth_scale` compares
held objects with the hand to tell when it is wrong.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stages.errors import InputError
from stages.geometry import FX, FY, IMAGE_HEIGHT, IMAGE_WIDTH, pixel_to_openni_mm

MIN_PIXELS = 12  # fewer object pixels in a box than this: no estimate
SURFACE_GAP_MM = 20.0  # consecutive depths of one surface inside a box lie this close together...
SURFACE_REACH_MM = 300.0  # ...and this close to the depth of the box's middle
OCCLUDER_MARGIN = 0.25  # the strips around a box tested for an occluder are this share of its size...
OCCLUDER_MIN_PX = 4  # ...and at least this wide
OCCLUDER_SIDES = 3  # an occluder's surface continues beyond this many sides of the box
SPAN_QUANTILES = np.array(
    [0.05, 0.1, 0.95]
)  # depth quantiles of the object's pixels: its visible span's start, its front, the span's end
EXTENT_PERCENTILES = (2.0, 98.0)  # robust width and height of the object's pixels...
EXTENT_SPREAD = 0.96  # ...which span this share of a uniformly covered face
_SPREAD_QUANTILES = np.array([EXTENT_PERCENTILES[0] / 100, 0.5, EXTENT_PERCENTILES[1] / 100])
# Horizontal footprints (long, short side, mm) of the elongated flat CAD-120 object types, typical
# household sizes: which side faces the camera sets their depth (see the module docstring). The
# others are about as deep as they are wide (plate, bowl, cloth, and a book: a footprint of 24 x 17 cm
# put it within 5 cm of the hand far less often on a fresh simulated corpus, because its box mostly
# holds the hand too and looks wider than either side; bench/RESULTS.md, "bench/held_objects.py").
TYPICAL_FOOTPRINT_MM: dict[str, tuple[float, float]] = {"remote": (180.0, 50.0)}
RAWTEXT_LAYOUT = (
    "per line the frame number, then 640 x 480 x 4 integers (R, G, B, depth in mm; rows, columns, channels)"
)


@dataclass(frozen=True)
class LiftedObject:
    """One object in one frame: centroid and axis-aligned size (x, y, z), OpenNI millimetres."""

    centroid_mm: np.ndarray
    extent_mm: np.ndarray


def read_depth_png(path: Path) -> np.ndarray:
    """A single-channel (16- or 8-bit) PNG as a 2D integer array of raw units."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            if image.mode not in ("I;16", "I;16B", "I;16L", "I", "L"):
                raise InputError(path, None, f"depth image has mode {image.mode}", "a single-channel 16-bit PNG")
            depth = np.asarray(image)
    except (OSError, UnidentifiedImageError, ValueError) as exc:
        raise InputError(path, None, f"cannot read depth image: {exc}", "a single-channel 16-bit PNG") from None
    if depth.ndim != 2 or depth.dtype.kind not in "ui" or (depth.dtype.kind == "i" and depth.min() < 0):
        raise InputError(
            path,
            None,
            f"depth image of shape {depth.shape} and type {depth.dtype}",
            "non-negative single-channel integers",
        )
    return depth


def clip_box(box: np.ndarray, shape: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """Integer pixel bounds (x0, y0, x1, y1), exclusive end, of a box clipped to the image."""
    height, width = shape
    x0 = max(int(np.floor(box[0])), 0)
    y0 = max(int(np.floor(box[1])), 0)
    x1 = min(int(np.ceil(box[2])) + 1, width)
    y1 = min(int(np.ceil(box[3])) + 1, height)
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    return x0, y0, x1, y1


def central_surface(crop: np.ndarray, histogram: np.ndarray, scale: float) -> tuple[int, int, int] | None:
    """The depth of the middle of the box (median of its central quarter) and the depth range
    (raw units, inclusive) of the surface there: the run of the box's depths, free of gaps wider
    than SURFACE_GAP_MM, holding that depth. `histogram` counts the crop's depths (0 not counted)."""
    h, w = crop.shape
    seeds = np.bincount(crop[h // 4 : h - h // 4, w // 4 : w - w // 4].ravel())  # the middle's depths
    seeds[0] = 0
    if seeds.sum() < MIN_PIXELS:
        seeds = histogram
    count = int(seeds.sum())
    if count < MIN_PIXELS:
        return None
    centre = int(np.searchsorted(np.cumsum(seeds), count // 2 + 1))  # the (upper) median depth
    depths = np.flatnonzero(histogram)  # sorted
    gaps = np.flatnonzero(np.diff(depths) > SURFACE_GAP_MM / scale)  # depths[g] | depths[g + 1]
    at = int(np.searchsorted(depths, centre))
    below, above = gaps[gaps < at], gaps[gaps >= at]
    low = int(depths[below[-1] + 1] if below.size else depths[0])
    high = int(depths[above[0]] if above.size else depths[-1])
    reach = int(SURFACE_REACH_MM / scale)
    return centre, max(low, centre - reach), min(high, centre + reach)


def surrounds_the_box(raw: np.ndarray, bounds: tuple[int, int, int, int], centre: int, scale: float) -> bool:
    """Whether the depth of the box's middle continues beyond the box on at least OCCLUDER_SIDES
    sides (the median of a strip just outside a side lies within SURFACE_GAP_MM of it): then it
    is the surface of something larger than the object and in front of it (a microwave wall
    hiding a cloth), not the object, which stands out from what lies behind it."""
    x0, y0, x1, y1 = bounds
    mx = max(OCCLUDER_MIN_PX, int(round(OCCLUDER_MARGIN * (x1 - x0))))
    my = max(OCCLUDER_MIN_PX, int(round(OCCLUDER_MARGIN * (y1 - y0))))
    wx0, wy0 = max(x0 - mx, 0), max(y0 - my, 0)
    window = raw[wy0 : y1 + my, wx0 : x1 + mx]
    tolerance = int(SURFACE_GAP_MM / scale)
    valid = window > 0
    not_above = valid & (window <= centre + tolerance)  # a strip's median is within the tolerance when
    not_below = window >= centre - tolerance  # half its readings lie on either side of its bounds
    x0, x1, y0, y1 = x0 - wx0, x1 - wx0, y0 - wy0, y1 - wy0
    continuing = 0
    for rows, cols in (
        (slice(0, y0), slice(x0, x1)),
        (slice(y1, None), slice(x0, x1)),
        (slice(y0, y1), slice(0, x0)),
        (slice(y0, y1), slice(x1, None)),
    ):
        n = np.count_nonzero(valid[rows, cols])
        if n and 2 * np.count_nonzero(not_above[rows, cols]) >= n and 2 * np.count_nonzero(not_below[rows, cols]) >= n:
            continuing += 1
    return continuing >= OCCLUDER_SIDES


def _spread(counts: np.ndarray) -> tuple[float, float]:
    """Median position and robust size (pixels) of a 1D pixel-count profile."""
    cumulative = np.cumsum(counts)
    low, middle, high = np.searchsorted(cumulative, _SPREAD_QUANTILES * cumulative[-1]).tolist()
    return float(middle), (high - low + 1) / EXTENT_SPREAD


def footprint_depth(footprint_mm: tuple[float, float], width_mm: float) -> float:
    """Depth of a flat object of this horizontal footprint (long, short side) seen this wide: the
    other side (area over visible width, between the short and the long side)."""
    long_side, short_side = footprint_mm
    return float(np.clip(long_side * short_side / max(width_mm, 1.0), short_side, long_side))


def lift_box(
    raw: np.ndarray,
    bounds: tuple[int, int, int, int],
    scale: float,
    flat: bool = False,
    footprint_mm: tuple[float, float] | None = None,
) -> LiftedObject | None:
    """The object inside pixel bounds of a raw depth image (`scale` mm per unit, 0 = no reading);
    None when too little of it shows or when the box's surface is an occluder's. A flat object
    (see flat_objects) of a known footprint is as deep as footprint_depth says; of an unknown one,
    as deep as it is wide, or as its top face's visible depth span."""
    x0, y0, x1, y1 = bounds
    crop = raw[y0:y1, x0:x1]
    histogram = np.bincount(crop.ravel())
    histogram[0] = 0
    found = central_surface(crop, histogram, scale)
    if found is None:
        return None
    centre, low, high = found
    cumulative = np.cumsum(histogram[low : high + 1])
    if cumulative[-1] < MIN_PIXELS or surrounds_the_box(raw, bounds, centre, scale):
        return None
    near, front, far = (low + np.searchsorted(cumulative, SPAN_QUANTILES * cumulative[-1])) * scale
    mask = (crop >= low) & (crop <= high)
    u, width_px = _spread(mask.sum(axis=0))
    v, height_px = _spread(mask.sum(axis=1))
    width, height = width_px * front / FX, height_px * front / FY
    if not flat:
        depth = min(width, height)
    elif footprint_mm is not None:
        depth = min(max(footprint_depth(footprint_mm, width), far - near), max(footprint_mm))
    else:
        depth = max(width, far - near)
    surface = pixel_to_openni_mm(x0 + u, y0 + v, front)
    centroid = surface * (1.0 + depth / 2.0 / float(np.linalg.norm(surface)))
    return LiftedObject(centroid_mm=centroid, extent_mm=np.array([width, height, depth]))


def lift_frame(
    raw: np.ndarray,
    boxes: np.ndarray,
    usable: np.ndarray,
    scale: float,
    flat: np.ndarray,
    footprints: Sequence[tuple[float, float] | None] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """Centroids and extents (K, 3) of one frame's usable boxes (K, 4); NaN where unknown.
    `footprints`: each object's typical footprint (TYPICAL_FOOTPRINT_MM), None where unknown."""
    k = boxes.shape[0]
    centroids = np.full((k, 3), np.nan)
    extents = np.full((k, 3), np.nan)
    for j in np.flatnonzero(usable):
        bounds = clip_box(boxes[j], raw.shape)
        footprint = footprints[int(j)] if j < len(footprints) else None
        lifted = lift_box(raw, bounds, scale, bool(flat[j]), footprint) if bounds is not None else None
        if lifted is not None:
            centroids[j] = lifted.centroid_mm
            extents[j] = lifted.extent_mm
    return centroids, extents


def png_depth(paths: list[Path | None], usable: np.ndarray) -> Iterator[tuple[int, np.ndarray]]:
    """(frame position, raw depth) for each frame with a Depth_<f>.png and a usable box."""
    for i, path in enumerate(paths):
        if path is not None and usable[i].any():
            yield i, read_depth_png(path)


def rawtext_depth(path: Path, positions: dict[int, int]) -> Iterator[tuple[int, np.ndarray]]:
    """(frame position, depth mm) for each line of a CAD-120 `<video_id>_rgbd.txt` whose frame
    number is in `positions` (frame number -> position). Lines are ~6 MB: one is parsed at a time."""
    expected = 1 + IMAGE_HEIGHT * IMAGE_WIDTH * 4
    with open(path, "rb") as stream:
        for number, line in enumerate(stream, start=1):
            line = line.strip()
            if line == b"END":
                return
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("error", DeprecationWarning)
                    values = np.fromstring(line, sep=",", dtype=np.int64)
            except (DeprecationWarning, ValueError):
                raise InputError(path, number, "a value that is not an integer", RAWTEXT_LAYOUT) from None
            if values.size != expected:
                raise InputError(path, number, f"{values.size} values", RAWTEXT_LAYOUT)
            if int(values[0]) in positions:
                yield positions[int(values[0])], values[1:].reshape(IMAGE_HEIGHT, IMAGE_WIDTH, 4)[..., 3]


def flat_objects(boxes: np.ndarray, usable: np.ndarray) -> np.ndarray:
    """(K,) True for the objects whose boxes (N, K, 4) are wider than tall in most of their usable
    frames: flat objects held level (plate, book, cloth), not upright ones that tilt to pour."""
    with np.errstate(invalid="ignore"):
        wide = (boxes[..., 2] - boxes[..., 0]) > (boxes[..., 3] - boxes[..., 1])
    return 2 * np.count_nonzero(wide & usable, axis=0) > np.count_nonzero(usable, axis=0)


def lift_objects(
    depth: Iterable[tuple[int, np.ndarray]],
    boxes: np.ndarray,
    usable: np.ndarray,
    depth_scale: float,
    object_types: Sequence[str] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """Centroids and extents (N, K, 3), OpenNI mm, from (frame position, raw depth) pairs; the
    objects' types (activityLabel.txt), when given, set the footprints of the flat ones."""
    n, k = boxes.shape[:2]
    centroids = np.full((n, k, 3), np.nan)
    extents = np.full((n, k, 3), np.nan)
    flat = flat_objects(boxes, usable)
    footprints = [TYPICAL_FOOTPRINT_MM.get(t) for t in object_types]
    for i, raw in depth:
        centroids[i], extents[i] = lift_frame(raw, boxes[i], usable[i], depth_scale, flat, footprints)
    return centroids, extents


# Affordances of an object while a hand holds it (labeling.txt), for the depth-scale check.
HELD_AFFORDANCES = frozenset({"movable", "pourable", "drinkable", "cleaner", "placeable"})
SCALE_GRID = np.geomspace(1 / 64, 64, 193)  # relative factors tried (16 per octave, about 4% apart)
MIN_CHECK_FRAMES = 10  # held frames needed to check the scale
MIN_OBJECT_FRAMES = 5  # an object's closest frames needed, when no labels say what is held
MAX_CHECK_FRAMES = 500  # evenly spaced subsample, to bound the grid search
CLOSEST_SHARE = 0.1  # an object's frames whose viewing ray passes closest to a hand
CONTACT_MM = 100.0  # an object whose closest frames come this near a hand (at some scale) is touched
HELD_REACH_MM = 500.0  # held objects no scale brings this near a hand are not where their boxes say


@dataclass(frozen=True)
class ScaleCheck:
    """What the skeleton says of the depth scale."""

    suggested: float  # the scale that brings the objects to the hand
    distance_mm: float  # their median distance from the nearer hand at the scale used
    basis: str  # "held" (frames labelled as holding them) or "closest" (frames nearest a hand)


def _fit_factor(centroids_mm: np.ndarray, hands_mm: np.ndarray) -> tuple[float, float, float]:
    """Factor f minimising the median distance of f * centroid (M, 3) to the nearer hand (M, 2, 3);
    that minimum, and the median distance at f = 1. Every lifted coordinate is proportional to the
    depth scale, so f is the ratio of the right scale to the one used."""
    if len(centroids_mm) > MAX_CHECK_FRAMES:
        keep = np.linspace(0, len(centroids_mm) - 1, MAX_CHECK_FRAMES).round().astype(int)
        centroids_mm, hands_mm = centroids_mm[keep], hands_mm[keep]
    scaled = SCALE_GRID[:, None, None, None] * centroids_mm[None, :, None, :]  # (G, M, 1, 3)
    median = np.median(np.linalg.norm(scaled - hands_mm[None], axis=-1).min(axis=-1), axis=1)  # (G,)
    best = int(np.argmin(median))
    at_one = float(np.median(np.linalg.norm(centroids_mm[:, None, :] - hands_mm, axis=-1).min(axis=-1)))
    return float(SCALE_GRID[best]), float(median[best]), at_one


def _closest_frames(centroids_mm: np.ndarray, hands_mm: np.ndarray) -> np.ndarray:
    """Frame indices (M,) of one object, most aligned first: the viewing rays of object and hand
    do not depend on the depth scale, so these are the frames where it is most likely touched."""
    ray = centroids_mm / np.linalg.norm(centroids_mm, axis=-1, keepdims=True)
    hand_ray = hands_mm / np.linalg.norm(hands_mm, axis=-1, keepdims=True)
    cosine = np.einsum("nc,nhc->nh", ray, hand_ray).max(axis=-1)
    order = np.argsort(-cosine, kind="stable")
    take = max(int(np.ceil(CLOSEST_SHARE * len(order))), min(len(order), MIN_CHECK_FRAMES))
    return order[:take]


def check_depth_scale(
    centroids_mm: np.ndarray, hands_mm: np.ndarray, held: np.ndarray, scale: float
) -> ScaleCheck | None:
    """The skeleton's view of the depth scale used for centroids_mm (N, K, 3), from both hand
    joints hands_mm (N, 2, 3) and the frames labelled as holding each object held (N, K).

    With enough held frames, all of them are fitted at once. Otherwise, or when no scale brings
    the held objects within HELD_REACH_MM of a hand (their boxes slid off them or they were
    hidden in most of those frames, so the fit would blame the scale for the tracker), each
    object's frames that come closest to a hand are fitted alone, and the objects whose fit
    reaches a hand (touched ones: the scene's other objects are never near the hand) are
    combined. None when neither gives enough frames.
    """
    usable = np.isfinite(centroids_mm).all(axis=-1) & np.isfinite(hands_mm).all(axis=(1, 2))[:, None]
    frames, objects = np.nonzero(held & usable)
    if len(frames) >= MIN_CHECK_FRAMES:
        factor, reached, distance = _fit_factor(centroids_mm[frames, objects], hands_mm[frames])
        if reached < HELD_REACH_MM:
            return ScaleCheck(factor * scale, distance, "held")
    fits = []
    for k in range(centroids_mm.shape[1]):
        frames = np.flatnonzero(usable[:, k])
        if len(frames) < MIN_OBJECT_FRAMES:
            continue
        frames = frames[_closest_frames(centroids_mm[frames, k], hands_mm[frames])]
        factor, reached, distance = _fit_factor(centroids_mm[frames, k], hands_mm[frames])
        if reached < CONTACT_MM:
            fits.append((factor, distance))
    if not fits:
        return None
    factors, distances = np.array(fits).T
    return ScaleCheck(float(np.median(factors)) * scale, float(np.median(distances)), "closest")
