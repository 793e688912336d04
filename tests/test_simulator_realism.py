"""bench/simulator_realism.py on a hand-written CAD-120 tree whose hits are counted by hand below.

The tree (labels only: activityLabel.txt and labeling.txt, one box per video):
    subject 1  A: null reaching moving placing null         B: reaching moving pouring moving pouring placing
    subject 3  C: null reaching opening reaching moving placing   D: moving placing reaching closing

Order 0. Held out 1, counts of C+D: reaching 3, moving 2, placing 2, opening 1, closing 1 -> top 3
reaching, moving, placing. A: reaching, moving, placing hit (3/3); B: moving hit, pouring miss,
moving hit, pouring miss, placing hit (3/5). Held out 3, counts of A+B: moving 3, then reaching,
pouring and placing 2 each -> by vocabulary order reaching, pouring (placing is 4th). C: reaching
hit, opening miss, reaching hit, moving hit, placing miss (3/5); D: placing miss, reaching hit,
closing miss (1/3). Total 10/16.

Order 1. Held out 1, rows of C+D: null {reaching}, reaching {opening, moving, closing},
opening {reaching}, moving {placing 2}, placing {reaching}. A: 3/3. B: moving hit; pouring after
moving miss; after pouring (unseen: the order-0 row) moving hit; pouring miss; placing (order-0
row) hit (3/5). Held out 3, rows of A+B: null {reaching}, reaching {moving 2}, moving {pouring 2,
placing 1}, placing {null}, pouring {moving, placing}. C: reaching hit, opening miss, reaching
after opening (unseen: order-0 row) hit, moving hit, placing hit (4/5). D: placing hit; reaching
after placing misses (the row holds only null, and a seen row is not replaced); closing miss (1/3).
Total 11/16.

Order 2. Held out 1: A: (null,) reaching hit, (null, reaching) {opening} moving miss,
(reaching, moving) {placing} hit (2/3). B: (reaching,) unseen -> order-1 row hit; (reaching,
moving) pouring miss; (moving, pouring) and (pouring,) unseen -> order-0 row: moving hit;
(pouring, moving) unseen -> order-1 moving {placing}: pouring miss; placing from the order-0
row hit (3/5). Held out 3: C: reaching hit, opening miss, (reaching, opening) -> order-0 row
reaching hit, (opening, reaching) -> order-1 reaching {moving} hit, (reaching, moving) {placing,
pouring} placing hit (4/5). D: (moving,) unseen -> order-1 moving {pouring, placing} placing hit;
(moving, placing) {null} reaching miss; (placing, reaching) -> order-1 reaching {moving} closing
miss (1/3). Total 10/16.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "bench" / "simulator_realism.py"

VIDEOS = {  # subject -> video id -> [(sub-activity, frames)]
    1: {
        "0101000001": [("null", 20), ("reaching", 30), ("moving", 50), ("placing", 40), ("null", 10)],
        "0101000002": [
            ("reaching", 34), ("moving", 40), ("pouring", 80), ("moving", 60), ("pouring", 90), ("placing", 36),
        ],
    },
    3: {
        "0303000001": [
            ("null", 40), ("reaching", 20), ("opening", 81), ("reaching", 10), ("moving", 45), ("placing", 30),
        ],
        "0303000002": [("moving", 70), ("placing", 50), ("reaching", 40), ("closing", 76)],
    },
}  # fmt: skip


def write_tree(root: Path) -> None:
    for subject, videos in VIDEOS.items():
        folder = root / f"Subject{subject}_annotations" / "arranging_objects"
        folder.mkdir(parents=True)
        labels, segments = [], []
        for video_id, segs in videos.items():
            labels.append(f"{video_id},arranging,subject{subject},1:box,")
            start = 1
            for sub_activity, n in segs:
                affordance = "stationary" if sub_activity in ("null", "opening", "closing") else "reachable"
                segments.append(f"{video_id},{start},{start + n - 1},{sub_activity},{affordance}")
                start += n
        (folder / "activityLabel.txt").write_text("\n".join(labels) + "\nEND\n")
        (folder / "labeling.txt").write_text("\n".join(segments) + "\n")


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def tree(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("realism") / "cad120"
    write_tree(root)
    return root


def test_metric_matches_the_hand_counted_hits(tree):
    done = run(str(tree), "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert {o: (t["hits"], t["positions"]) for o, t in result["top3"].items()} == {
        "0": (10, 16),
        "1": (11, 16),
        "2": (10, 16),
    }
    assert result["top3"]["1"]["figure"] == 0.6875
    assert result["videos"] == 4 and result["subjects"] == [1, 3]


def test_sequence_statistics_of_the_tree(tree):
    result = json.loads(run(str(tree), "--json").stdout)
    assert result["segments_per_video"] == {"min": 4, "median": 5.5, "max": 6}
    assert result["segment_length"]["reaching"] == {"median": 30, "min": 10, "max": 40}
    assert result["segment_length"]["pouring"] == {"median": 85, "min": 80, "max": 90}
    assert "eating" not in result["segment_length"]
    assert result["null_share"] == round(3 / 21, 4)
    assert result["first_share"] == {"null": 0.5, "reaching": 0.25, "moving": 0.25}
    assert result["last_share"] == {"placing": 0.5, "null": 0.25, "closing": 0.25}
    assert result["real"]["top3"] == {"0": 0.738, "1": 0.908, "2": 0.921}


def test_table_prints_beside_the_real_values_and_ends_with_the_json(tree):
    done = run(str(tree))
    lines = done.stdout.strip().splitlines()
    assert json.loads(lines[-1])["top3"]["0"]["figure"] == 0.625
    order0 = next(line for line in lines if "order 0" in line)
    assert "0.625 (10/16)" in order0 and order0.rstrip().endswith("0.738")


def test_a_tree_of_one_subject_is_refused(tmp_path):
    root = tmp_path / "cad120"
    write_tree(root)
    for path in (root / "Subject3_annotations").rglob("*"):
        if path.is_file():
            path.unlink()
    done = run(str(root))
    assert done.returncode == 1
    assert "at least two subjects" in done.stderr and "1 subject(s)" in done.stderr


def test_a_folder_without_annotations_names_it(tmp_path):
    done = run(str(tmp_path))
    assert done.returncode == 1
    assert str(tmp_path) in done.stderr and "Subject<N>_annotations" in done.stderr
