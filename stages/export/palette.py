"""Fixed colours for the visual outputs, so that a class has one colour in Foxglove and Rerun.

Tables are indexed like the vocabularies in schemas.vocab (index k = the k-th label); the last
row of each is the colour of "unknown" (no label covers the frame). RGBA, 0..255.
"""

from __future__ import annotations

import numpy as np

from schemas.vocab import AFFORDANCES, SUB_ACTIVITIES

UNKNOWN_RGBA = (150, 150, 150, 255)

# One hue per affordance, stationary deliberately dull so the object being used stands out.
_AFFORDANCE_RGBA = {
    "movable": (31, 119, 180, 255),
    "stationary": (110, 110, 110, 255),
    "reachable": (44, 160, 44, 255),
    "pourable": (255, 127, 14, 255),
    "pourto": (188, 189, 34, 255),
    "containable": (140, 86, 75, 255),
    "drinkable": (23, 190, 207, 255),
    "openable": (214, 39, 40, 255),
    "placeable": (148, 103, 189, 255),
    "closeable": (227, 119, 194, 255),
    "cleanable": (174, 199, 232, 255),
    "cleaner": (255, 187, 120, 255),
}

_SUB_ACTIVITY_RGBA = {
    "reaching": (44, 160, 44, 255),
    "moving": (31, 119, 180, 255),
    "pouring": (255, 127, 14, 255),
    "eating": (140, 86, 75, 255),
    "drinking": (23, 190, 207, 255),
    "opening": (214, 39, 40, 255),
    "placing": (148, 103, 189, 255),
    "closing": (227, 119, 194, 255),
    "null": (199, 199, 199, 255),
    "cleaning": (255, 187, 120, 255),
}

AFFORDANCE_RGBA: np.ndarray = np.array([_AFFORDANCE_RGBA[a] for a in AFFORDANCES] + [UNKNOWN_RGBA], dtype=np.uint8)
SUB_ACTIVITY_RGBA: np.ndarray = np.array(
    [_SUB_ACTIVITY_RGBA[s] for s in SUB_ACTIVITIES] + [UNKNOWN_RGBA], dtype=np.uint8
)


def rgba_lookup(table: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Colours (..., 4) uint8 for label indices (...); index -1 (unknown) maps to the last row."""
    return table[np.where(np.asarray(indices) < 0, len(table) - 1, indices)]


def packed_rgba(table: np.ndarray) -> list[int]:
    """0xRRGGBBAA integers, the form rerun's colour components take."""
    t = table.astype(np.uint32)
    return [int(v) for v in (t[:, 0] << 24) | (t[:, 1] << 16) | (t[:, 2] << 8) | t[:, 3]]
