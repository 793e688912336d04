"""How predictable a CAD-120 tree's activities are, against the real dataset (issue 13's realism metric).

The metric: per video the sequence of its segments' sub-activity labels in time order (null
included). For each held-out subject s, a table counts context -> next label over the other
subjects' videos, the context being the previous `order` labels (fewer at a video's start; every
position of a training video is counted, position 0 with the empty context; order 0: no
context). For every position i >= 1 of s's videos whose label is not null, the row of its true
context is taken (when that context was never seen: the order-1 row of its last label, then the
order-0 row), its labels are ranked by count, null excluded, and a hit is scored when the true
label is among the first 3. Ties in the ranking go by the vocabulary order of
schemas.vocab.SUB_ACTIVITIES (reaching, moving, pouring, eating, drinking, opening, placing,
closing, null, cleaning); only labels the row has seen are ranked, so a row may rank fewer than
3. The figure is hits / positions over all held-out subjects. Beside it: segments per video, the
median segment length per sub-activity, the share of null segments and of each first and last
sub-activity, with CAD120.md's real values.

Labels are read with the project's CAD-120 reader (activityLabel.txt, labeling.txt), so any tree
`atcrf convert cad120` accepts works, skeleton and object files not needed. Without ROOT the
default benchmark corpus is simulated without depth at --seed into a temporary folder.

    .venv/bin/python bench/simulator_realism.py [ROOT] [--seed N] [--json]

Prints a table, then one JSON object as its last line (only the JSON with --json). Exit 1 when
the tree holds no labelled videos or fewer than two subjects.
"""

from __future__ import annotations

import argparse
import collections
import json
import statistics
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO)]

from schemas.vocab import SUB_ACTIVITIES, SUB_ACTIVITY_INDEX  # noqa: E402
from stages.errors import InputError  # noqa: E402
from stages.ingest.cad120 import Findings, find_videos, read_activity_label, read_labeling  # noqa: E402

ORDERS = (0, 1, 2)
TOP_K = 3
NULL = "null"

# CAD120.md and issue 13: the real ground truth.
REAL_TOP3 = {0: 0.738, 1: 0.908, 2: 0.921}
REAL_SEGMENTS_PER_VIDEO = {"min": 3, "median": 10, "max": 25}
REAL_LENGTH = {  # frames: median, min, max
    "reaching": (33, 5, 110),
    "moving": (51, 3, 165),
    "placing": (37, 8, 96),
    "null": (34, 9, 510),
    "opening": (81, 39, 198),
    "closing": (76, 35, 149),
    "pouring": (84, 37, 194),
    "drinking": (51, 16, 125),
    "eating": (35, 7, 89),
    "cleaning": (171, 66, 271),
}
REAL_NULL_SHARE = 169 / 1207
REAL_VIDEOS = 126
REAL_FIRST = {"null": 96 / REAL_VIDEOS, "moving": 18 / REAL_VIDEOS, "reaching": 12 / REAL_VIDEOS}
REAL_LAST = {"null": 49 / REAL_VIDEOS, "placing": 44 / REAL_VIDEOS, "closing": 26 / REAL_VIDEOS}


@dataclass(frozen=True)
class LabelledVideo:
    subject: int
    activity: str
    video_id: str
    labels: tuple[str, ...]  # segments' sub-activities in time order
    lengths: tuple[int, ...]  # segments' frame counts


def read_tree(root: Path) -> list[LabelledVideo]:
    """Every video of the tree that has ground-truth segments."""
    videos = []
    unbounded = np.array([1, np.iinfo(np.int64).max])  # labels only: no skeleton frames to clip to
    for ref in find_videos(root):
        findings = Findings()
        label = read_activity_label(ref, findings)
        labeling = read_labeling(ref, label, unbounded, findings)
        if labeling is None:
            continue
        segments = labeling.segments
        videos.append(
            LabelledVideo(
                subject=ref.subject,
                activity=label.activity,
                video_id=ref.video_id,
                labels=tuple(s.sub_activity for s in segments),
                lengths=tuple(s.end_frame - s.start_frame + 1 for s in segments),
            )
        )
    return videos


def context_table(sequences: list[tuple[str, ...]], order: int) -> dict[tuple[str, ...], collections.Counter]:
    """Context (the previous `order` labels, fewer at the start) -> counts of the next label."""
    rows: dict[tuple[str, ...], collections.Counter] = collections.defaultdict(collections.Counter)
    for seq in sequences:
        for i, label in enumerate(seq):
            rows[seq[max(0, i - order) : i]][label] += 1
    return dict(rows)


def ranked(row: collections.Counter) -> list[str]:
    """The row's labels but null, by count (descending), ties in vocabulary order."""
    return sorted((lab for lab in row if lab != NULL), key=lambda lab: (-row[lab], SUB_ACTIVITY_INDEX[lab]))


def top_k_hits(videos: list[LabelledVideo], order: int, k: int = TOP_K) -> tuple[int, int]:
    """(hits, positions) of the leave-one-subject-out top-k next-label prediction at `order`."""
    hits = positions = 0
    for held_out in sorted({v.subject for v in videos}):
        train = [v.labels for v in videos if v.subject != held_out]
        tables = {o: context_table(train, o) for o in {0, 1, order}}
        for video in (v for v in videos if v.subject == held_out):
            seq = video.labels
            for i in range(1, len(seq)):
                if seq[i] == NULL:
                    continue
                context = seq[max(0, i - order) : i]
                row = tables[order].get(context)
                if row is None and order > 1:
                    row = tables[1].get(context[-1:])
                if row is None:
                    row = tables[0][()]
                positions += 1
                hits += seq[i] in ranked(row)[:k]
    return hits, positions


def measure(videos: list[LabelledVideo]) -> dict:
    """The metric at ORDERS and the sequence statistics, as one JSON-ready dict."""
    top3 = {}
    for order in ORDERS:
        hits, positions = top_k_hits(videos, order)
        top3[str(order)] = {"hits": hits, "positions": positions, "figure": round(hits / positions, 4)}
    counts = [len(v.labels) for v in videos]
    lengths: dict[str, list[int]] = collections.defaultdict(list)
    for v in videos:
        for label, n in zip(v.labels, v.lengths):
            lengths[label].append(n)
    n = len(videos)
    first = collections.Counter(v.labels[0] for v in videos)
    last = collections.Counter(v.labels[-1] for v in videos)
    return {
        "videos": n,
        "subjects": sorted({v.subject for v in videos}),
        "top3": top3,
        "segments_per_video": {"min": min(counts), "median": statistics.median(counts), "max": max(counts)},
        "segment_length": {
            lab: {"median": statistics.median(lengths[lab]), "min": min(lengths[lab]), "max": max(lengths[lab])}
            for lab in SUB_ACTIVITIES
            if lengths[lab]
        },
        "null_share": round(len(lengths[NULL]) / sum(counts), 4),
        "first_share": {lab: round(c / n, 4) for lab, c in first.most_common()},
        "last_share": {lab: round(c / n, 4) for lab, c in last.most_common()},
    }


def real_values() -> dict:
    """CAD120.md's figures in the layout of `measure`."""
    return {
        "top3": {str(o): v for o, v in REAL_TOP3.items()},
        "segments_per_video": REAL_SEGMENTS_PER_VIDEO,
        "segment_length": {lab: {"median": m, "min": lo, "max": hi} for lab, (m, lo, hi) in REAL_LENGTH.items()},
        "null_share": round(REAL_NULL_SHARE, 4),
        "first_share": {lab: round(v, 4) for lab, v in REAL_FIRST.items()},
        "last_share": {lab: round(v, 4) for lab, v in REAL_LAST.items()},
    }


def table(result: dict, where: str) -> str:
    real = result["real"]
    rows = [f"realism of {where}: {result['videos']} videos, subjects {result['subjects']}", ""]
    rows.append(f"{'':44}{'this tree':>16}{'CAD-120':>16}")

    def row(name: str, here: str, there: str) -> None:
        rows.append(f"{name:44}{here:>16}{there:>16}")

    for order in ORDERS:
        t = result["top3"][str(order)]
        row(f"top-3 next sub-activity, order {order}", f"{t['figure']:.3f} ({t['hits']}/{t['positions']})",
            f"{REAL_TOP3[order]:.3f}")  # fmt: skip
    s, rs = result["segments_per_video"], real["segments_per_video"]
    row("segments per video, min / median / max", f"{s['min']} / {s['median']:g} / {s['max']}",
        f"{rs['min']} / {rs['median']} / {rs['max']}")  # fmt: skip
    row("null share of segments", f"{result['null_share']:.3f}", f"{real['null_share']:.3f}")
    for key, name in (("first_share", "first"), ("last_share", "last")):
        for lab in dict.fromkeys([*real[key], *result[key]]):
            here, there = result[key].get(lab), real[key].get(lab)
            row(f"{name} sub-activity {lab} (share of videos)", "-" if here is None else f"{here:.3f}",
                "-" if there is None else f"{there:.3f}")  # fmt: skip
    rows.append("segment length in frames, median (min-max):")
    for lab in SUB_ACTIVITIES:
        here, there = result["segment_length"].get(lab), real["segment_length"][lab]
        text = "-" if here is None else f"{here['median']:g} ({here['min']}-{here['max']})"
        row(f"  {lab}", text, f"{there['median']} ({there['min']}-{there['max']})")
    return "\n".join(rows)


def simulated_default_corpus(out: Path, seed: int) -> Path:
    from stages.ingest.simulate import SimulationConfig, simulate_cad120

    simulate_cad120(out, SimulationConfig(seed=seed, depth=False))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("root", nargs="?", type=Path, help="a CAD-120 tree (default: simulate the default corpus)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulated corpus when no ROOT is given")
    parser.add_argument("--json", action="store_true", help="print only the JSON object")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        if args.root is None:
            root, where = (
                simulated_default_corpus(Path(tmp) / "corpus", args.seed),
                f"the default corpus, seed {args.seed}",
            )
        else:
            root, where = args.root, str(args.root)
        try:
            videos = read_tree(root)
        except InputError as err:
            print(f"simulator_realism: {err}", file=sys.stderr)
            return 1
    subjects = {v.subject for v in videos}
    if len(subjects) < 2:
        print(
            f"simulator_realism: {where}: {len(videos)} labelled videos of {len(subjects)} subject(s); "
            "leave-one-subject-out needs labelled videos (labeling.txt) of at least two subjects",
            file=sys.stderr,
        )
        return 1
    result = {"root": where, **measure(videos), "real": real_values()}
    if not args.json:
        print(table(result, where))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
