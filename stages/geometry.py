"""Coordinate conventions shared by every reader and writer (see schemas/msg/SessionInfo.msg).

Canonical frame `kinect`: metres, x forward (away from the camera), y left, z up (REP-103).
OpenNI / CAD-120 millimetres: x right, y up, z away from the camera.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

# CAD-120's depth-to-point projection (dataset authors' code), in OpenNI axes and millimetres.
IMAGE_WIDTH = 640
IMAGE_HEIGHT = 480
CX = 320.0
CY = 240.0
FX = 640.0 / 1.1147  # pixels
FY = 480.0 / 0.8336


def openni_mm_to_canonical(p: np.ndarray) -> np.ndarray:
    """(..., 3) OpenNI millimetres -> (..., 3) canonical metres: x = z/1000, y = -x/1000, z = y/1000."""
    p = np.asarray(p, dtype=np.float64)
    return np.stack([p[..., 2], -p[..., 0], p[..., 1]], axis=-1) / 1000.0


def canonical_to_openni_mm(q: np.ndarray) -> np.ndarray:
    """Inverse of openni_mm_to_canonical."""
    q = np.asarray(q, dtype=np.float64)
    return np.stack([-q[..., 1], q[..., 2], q[..., 0]], axis=-1) * 1000.0


def pixel_to_openni_mm(u: ArrayLike, v: ArrayLike, depth_mm: ArrayLike) -> np.ndarray:
    """CAD-120's back-projection: X = (u-320) d 1.1147/640, Y = (240-v) d 0.8336/480, Z = d."""
    d = np.asarray(depth_mm, dtype=np.float64)
    x = (np.asarray(u, dtype=np.float64) - CX) * d / FX
    y = (CY - np.asarray(v, dtype=np.float64)) * d / FY
    return np.stack([x, y, d], axis=-1)


def openni_mm_to_pixel(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Projection of OpenNI millimetres onto the 640x480 image (inverse of pixel_to_openni_mm)."""
    p = np.asarray(p, dtype=np.float64)
    z = p[..., 2]
    return p[..., 0] * FX / z + CX, CY - p[..., 1] * FY / z
