"""Which frames of a segment the features look at, and path lengths over them in O(1).

The original computed features on every 5th frame (FEATURES_SPEC 9.3). Here the frame stride is
a parameter: a segment [a, b] (0-based frame positions, inclusive) is sampled at
a, a + s, a + 2s, ... and always at its last frame b, so its first and last frames are the true
bounds whatever the stride. Sampling is anchored at each segment's start (as in the original, which
always kept a segment's first frame); `StridedPathLength` still gives the summed step length over
the sampled frames of any [a, b] in O(1), from one cumulative sum per residue of the frame index
modulo the stride.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEFAULT_STRIDE = 5
"""The original's choice (every 5th frame); see bench/features.py for the cost of other strides."""


def check_stride(stride: int) -> int:
    if int(stride) != stride or stride < 1:
        raise ValueError(f"frame stride must be a positive integer, got {stride!r}")
    return int(stride)


@dataclass(frozen=True)
class SampledSegments:
    """The sampled frames of P segments; `starts`, `ends` are (P,) 0-based inclusive positions."""

    starts: np.ndarray
    ends: np.ndarray
    stride: int

    @classmethod
    def of(cls, starts: np.ndarray, ends: np.ndarray, stride: int) -> SampledSegments:
        starts = np.asarray(starts, dtype=np.int64).reshape(-1)
        ends = np.asarray(ends, dtype=np.int64).reshape(-1)
        if starts.shape != ends.shape or np.any(ends < starts) or np.any(starts < 0):
            raise ValueError("sampled segments need 0 <= start <= end for every segment")
        return cls(starts, ends, check_stride(stride))

    def take(self, rows: np.ndarray) -> SampledSegments:
        """The segments of index `rows`, in that order."""
        return SampledSegments(self.starts[rows], self.ends[rows], self.stride)

    @property
    def n_on_grid(self) -> np.ndarray:
        """Samples a, a + s, ... that do not pass b."""
        return (self.ends - self.starts) // self.stride + 1

    @property
    def n_sampled(self) -> np.ndarray:
        """(P,) the number of sampled frames (the grid plus b when b is off the grid)."""
        off_grid = (self.ends - self.starts) % self.stride != 0
        return self.n_on_grid + off_grid

    @property
    def middles(self) -> np.ndarray:
        """(P,) the middle sampled frame: rank (n - 1) // 2 of the n sampled frames."""
        rank = (self.n_sampled - 1) // 2
        return np.where(rank < self.n_on_grid, self.starts + rank * self.stride, self.ends)

    def flat(self) -> tuple[np.ndarray, np.ndarray]:
        """All sampled frames of all segments concatenated, and each segment's offset into them
        (for np.ufunc.reduceat)."""
        n = self.n_sampled
        offsets = np.concatenate([[0], np.cumsum(n)[:-1]]).astype(np.int64)
        rank = np.arange(int(n.sum()), dtype=np.int64) - np.repeat(offsets, n)
        frames = np.minimum(np.repeat(self.starts, n) + rank * self.stride, np.repeat(self.ends, n))
        return frames, offsets


class StridedPathLength:
    """Summed Euclidean step lengths of per-frame points along the sampled frames of any segment.

    `points` is (N, M, 3): M tracks (objects or joints) over N frames. For a segment [a, b] the
    path is a -> a + s -> ... -> a + m s -> b (m = (b - a) // s), so the length is
    sum_i |x(a + (i + 1) s) - x(a + i s)| over the grid, from a prefix sum over frames of the same
    residue modulo s, plus the one partial step to b. O(N M) to build, O(M) per segment.
    """

    def __init__(self, points: np.ndarray, stride: int):
        points = np.asarray(points, dtype=np.float64)
        self.points = points
        self.stride = check_stride(stride)
        n = points.shape[0]
        s = self.stride
        steps = np.zeros(points.shape[:2])
        if n > s:
            steps[: n - s] = np.linalg.norm(points[s:] - points[:-s], axis=-1)
        padded = np.zeros((-(-n // s) * s,) + steps.shape[1:])
        padded[:n] = steps
        # cumulative[t] = steps[t] + steps[t - s] + steps[t - 2s] + ...
        self.cumulative = np.cumsum(padded.reshape(-1, s, *steps.shape[1:]), axis=0).reshape(padded.shape)[:n]

    def __call__(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """(P, M) path lengths of the segments [starts, ends] (0-based inclusive positions)."""
        a = np.asarray(starts, dtype=np.int64)
        b = np.asarray(ends, dtype=np.int64)
        s = self.stride
        m = (b - a) // s
        last_grid = a + m * s
        upper = self.cumulative[np.maximum(last_grid - s, 0)]
        lower = np.where((a >= s)[:, None], self.cumulative[np.maximum(a - s, 0)], 0.0)
        grid = np.where((m >= 1)[:, None], upper - lower, 0.0)
        tail = np.linalg.norm(self.points[b] - self.points[last_grid], axis=-1)
        return grid + tail
