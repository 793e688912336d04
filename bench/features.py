"""Feature extraction time per session and the frame stride's effect on it.

Session: the synthetic one of the features tests (tests/features_synthetic.py) with noise, 500
frames, 3 objects, 10 ground-truth segments (CAD-120's median video), and a 1300-frame one (the
longest). Prints one line per figure, best of REPEATS runs: per-frame quantities, raw features of
the ground-truth segments, Arrow tables, binning; and, for the segmentation DP, the additive-model
features of every candidate segment up to L frames long in one vectorised call.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]

import numpy as np  # noqa: E402
from features_synthetic import synthetic_session  # noqa: E402

from stages.features.binning import apply_bins, fit_bins, to_graph_arrays  # noqa: E402
from stages.features.frame import frame_quantities  # noqa: E402
from stages.features.prefix import AdditiveFeatures  # noqa: E402
from stages.features.segment import features_for_segments, raw_features  # noqa: E402

REPEATS = 5
STRIDES = (1, 2, 5, 10)
MAX_LENGTH = 100  # L of the DP candidates


def best(fn, repeats: int = REPEATS) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def session_of(n_frames: int, n_segments: int):
    bounds = np.linspace(0, n_frames, n_segments + 1).astype(int)
    segments = tuple((int(a) + 1, int(b)) for a, b in zip(bounds[:-1], bounds[1:]))
    return synthetic_session(
        n_frames=n_frames,
        object_positions=((2, 0.5, 0.8), (2.5, -0.5, 0.9), (1.8, 0.0, 0.85)),
        segments=segments,
        seed=1,
    )


def main() -> None:
    for n_frames, n_segments in ((500, 10), (1300, 25)):
        session = session_of(n_frames, n_segments)
        segments = [(s.start_frame, s.end_frame) for s in session.ground_truth.segments]
        frames = frame_quantities(session)
        print(f"{n_frames} frames, 3 objects, {n_segments} segments")
        print(f"  frame quantities: {best(lambda: frame_quantities(session)) * 1e3:.2f} ms")
        for stride in STRIDES:
            t_raw = best(lambda: raw_features(session, stride=stride))
            t_seg = best(lambda: features_for_segments(frames, segments, stride))
            features = features_for_segments(frames, segments, stride)
            t_tables = best(lambda: features.tables())
            thresholds = fit_bins([features])
            t_fit = best(lambda: fit_bins([features]))
            t_bin = best(lambda: to_graph_arrays(apply_bins(features, thresholds)))
            print(
                f"  stride {stride:2d}: raw_features {t_raw * 1e3:.2f} ms (segments only {t_seg * 1e3:.2f} ms), tables "
                f"{t_tables * 1e3:.2f} ms, fit_bins(1 session) {t_fit * 1e3:.2f} ms, "
                f"apply_bins+graph {t_bin * 1e3:.2f} ms"
            )
        for stride in (1, 5):
            additive = AdditiveFeatures(frames, stride)
            ends = np.arange(n_frames)
            starts = (ends[:, None] - np.arange(MAX_LENGTH)[None, :]).ravel()
            ends = np.repeat(ends, MAX_LENGTH)
            keep = starts >= 0
            starts, ends = starts[keep], ends[keep]
            t_build = best(lambda: AdditiveFeatures(frames, stride))
            t_all = best(lambda: additive.segment(starts, ends), repeats=3)
            t_per_end = best(
                lambda: [
                    additive.segment(np.arange(max(0, e - MAX_LENGTH + 1), e + 1), np.full(min(e + 1, MAX_LENGTH), e))
                    for e in range(n_frames)
                ],
                repeats=3,
            )
            print(
                f"  additive DP candidates, stride {stride}: precompute {t_build * 1e3:.2f} ms, {starts.size} segments "
                f"(L <= {MAX_LENGTH}) in one call {t_all * 1e3:.1f} ms = {t_all / starts.size * 1e6:.2f} us per "
                f"segment; one call per end frame {t_per_end * 1e3:.1f} ms"
            )


if __name__ == "__main__":
    main()
