"""Scoring anticipations: the truth per position, the run tables (round trip to the per-frame
labels), the metrics by hand and against a per-frame count, the next-segment protocol, the step."""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pipeline.engine.step import Fold, StepContext
from pipeline.steps import evaluate_anticipation
from schemas.anticipation_tables import ANTICIPATION_METRICS, NON_NULL_SUFFIX
from schemas.detection_tables import METRICS_SCHEMA
from schemas.files import ANTICIPATIONS_FILE, NEXT_SEGMENT_FILE, OBJECT_ANTICIPATIONS_FILE
from schemas.vocab import AFFORDANCE_INDEX, AFFORDANCES, SUB_ACTIVITIES, SUB_ACTIVITY_INDEX
from stages.anticipation.hypotheses import NULL_SUB_ACTIVITY, Anticipation, Hypothesis
from stages.anticipation.scoring import (
    anticipation_metrics,
    anticipation_tables,
    next_segment_metrics,
    next_segment_rows,
)
from stages.anticipation.truth import frame_truth
from stages.evaluation.metrics import classification_scores
from stages.session import Labeling, SegmentLabel

S = SUB_ACTIVITY_INDEX
A = AFFORDANCE_INDEX


def _hyp(weight, sub, aff) -> Hypothesis:
    return Hypothesis(weight, np.array(sub, dtype=np.int64), np.array(aff, dtype=np.int64).reshape(len(sub), -1))


def hand_example(method: str = "m") -> tuple[list[Anticipation], np.ndarray, np.ndarray]:
    """One session of 10 positions, one object. Truth: positions 0-3 reaching/reachable, 4-5
    null/stationary, 6-7 moving/movable, 8-9 unlabelled. Anticipation at 1 (positions 2..7, four
    hypotheses, the fourth beyond the top 3) and at 5 (positions 6..11: 6, 7 scored, 8, 9
    unlabelled, 10, 11 past the end)."""
    r, m, p = S["reaching"], S["moving"], S["pouring"]
    reach, still, move = A["reachable"], A["stationary"], A["movable"]
    at_1 = Anticipation(
        "s1",
        method,
        "ground_truth",
        1,
        3.0,
        (
            _hyp(0.4, [r, r, m, m, p, p], [reach, reach, still, still, still, still]),
            _hyp(0.3, [r, m, m, m, m, p], [reach] * 6),
            _hyp(0.2, [m, r, m, m, p, p], [move] * 6),
            _hyp(0.1, [S["eating"]] * 4 + [m, m], [move] * 6),
        ),
    )
    at_5 = Anticipation(
        "s1",
        method,
        "ground_truth",
        5,
        3.0,
        (_hyp(0.6, [m] + [r] * 5, [still] * 6), _hyp(0.4, [r] + [m] * 5, [move] * 6)),
    )
    truth_sub = np.array([r] * 4 + [NULL_SUB_ACTIVITY] * 2 + [m] * 2 + [-1] * 2)
    truth_aff = np.array([reach] * 4 + [still] * 2 + [move] * 2 + [-1] * 2)[:, None]
    return [at_1, at_5], truth_sub, truth_aff


def _metrics(columns: dict[str, list]) -> dict[tuple[str, str], tuple[float, int]]:
    return {
        (t, metric): (v, n)
        for t, metric, v, n in zip(columns["target"], columns["metric"], columns["value"], columns["n"])
    }


def test_frame_truth_maps_source_frame_numbers_onto_positions():
    labeling = Labeling(
        "ground_truth",
        "ground_truth",
        "a",
        (7,),
        (
            SegmentLabel(2, 3, "reaching", ("reachable",)),
            SegmentLabel(4, 8, "moving", ("movable",)),
            SegmentLabel(9, 9, "placing", ("placeable",)),
        ),
    )
    # a source numbering with a gap (frames 4-6 missing) and frame 1 before the ground truth
    sub, aff = frame_truth(labeling, np.array([1, 2, 3, 7, 8, 9, 10]), 1)
    assert sub.tolist() == [-1, S["reaching"], S["reaching"], S["moving"], S["moving"], S["placing"], -1]
    assert aff[:, 0].tolist() == [-1, A["reachable"], A["reachable"], A["movable"], A["movable"], A["placeable"], -1]
    sub, aff = frame_truth(labeling, np.arange(1, 5), 1)  # at the nominal rate: frame = position + 1
    assert sub.tolist() == [-1, S["reaching"], S["reaching"], S["moving"]]
    sub, aff = frame_truth(None, np.arange(1, 4), 2)
    assert sub.tolist() == [-1] * 3 and aff.shape == (3, 2) and (aff == -1).all()
    with pytest.raises(ValueError, match=r"segment 0 \(frames 2..3\) has 1 affordances, expected one per object \(2\)"):
        frame_truth(labeling, np.arange(1, 5), 2)


def test_hand_example_tables_cut_runs_where_label_or_truth_changes():
    anticipations, truth_sub, truth_aff = hand_example()
    sub, obj = anticipation_tables(anticipations, truth_sub, truth_aff, "1", "Subject1", [7])
    rows = sub.filter(pa.compute.equal(sub.column("observed_until_frame"), 5)).to_pylist()
    assert [(r["rank"], r["first_frame"], r["last_frame"], r["sub_activity"], r["truth"]) for r in rows] == [
        (0, 6, 6, "moving", "moving"),
        (0, 7, 7, "reaching", "moving"),
        (0, 8, 11, "reaching", None),  # unlabelled (8, 9) and past the end (10, 11): no truth
        (1, 6, 6, "reaching", "moving"),
        (1, 7, 7, "moving", "moving"),
        (1, 8, 11, "moving", None),
    ]
    assert set(sub.column("rank").to_pylist()) == {0, 1, 2}  # the fourth hypothesis is beyond the top 3
    assert set(obj.column("object_id").to_pylist()) == {7}
    assert obj.filter(pa.compute.equal(obj.column("rank"), 0)).column("weight").to_pylist() == [0.4] * 3 + [0.6] * 2


def test_hand_example_metrics():
    anticipations, truth_sub, truth_aff = hand_example()
    tables = anticipation_tables(anticipations, truth_sub, truth_aff, "1", "Subject1", [7])
    got = _metrics(anticipation_metrics(*tables, "1", "Subject1"))
    nn = NON_NULL_SUFFIX
    expected = {
        # rank 0 right at 2, 3 (of 2..7) and 6 (of 6, 7): 3 of 8 scored frames; 2 of them null, always missed
        ("sub_activity", "micro_pr"): (3 / 8, 8),
        # classes reaching (P 2/3, R 1), moving (P 1/3, R 1/4), pouring (0, 0), null (0, 0)
        ("sub_activity", "macro_precision"): ((2 / 3 + 1 / 3) / 4, 8),
        ("sub_activity", "macro_recall"): ((1 + 1 / 4) / 4, 8),
        ("sub_activity", "macro_f1"): ((0.8 + 2 / 7) / 4, 8),
        # ranks 0-2 hold the truth at 2, 3, 6 (the fourth would add 7) and at 6, 7
        ("sub_activity", "top3"): (5 / 8, 8),
        ("sub_activity", "micro_pr" + nn): (3 / 6, 6),
        # without null: reaching (2/3, 1), moving (1, 1/4), pouring (0, 0)
        ("sub_activity", "macro_precision" + nn): ((2 / 3 + 1) / 3, 6),
        ("sub_activity", "macro_recall" + nn): ((1 + 1 / 4) / 3, 6),
        ("sub_activity", "macro_f1" + nn): ((0.8 + 0.4) / 3, 6),
        ("sub_activity", "top3" + nn): (5 / 6, 6),
        ("affordance", "micro_pr"): (4 / 8, 8),
        # movable (P 0, R 0), stationary (1/3, 1), reachable (1, 1)
        ("affordance", "macro_precision"): ((1 / 3 + 1) / 3, 8),
        ("affordance", "macro_recall"): (2 / 3, 8),
        ("affordance", "macro_f1"): ((0.5 + 1) / 3, 8),
        ("affordance", "top3"): (1.0, 8),
        # the frames whose true sub-activity is null (4, 5, where rank 0 had the affordance right) left out
        ("affordance", "micro_pr" + nn): (2 / 6, 6),
        ("affordance", "macro_precision" + nn): (1 / 3, 6),
        ("affordance", "macro_recall" + nn): (1 / 3, 6),
        ("affordance", "macro_f1" + nn): (1 / 3, 6),
        ("affordance", "top3" + nn): (1.0, 6),
    }
    assert got.keys() == expected.keys()
    for key, (value, n) in expected.items():
        assert got[key][0] == pytest.approx(value), key
        assert got[key][1] == n, key


def test_unscored_frames_do_not_change_the_metrics():
    """Labels anticipated past the session's end or where no truth covers the frame do not count."""
    anticipations, truth_sub, truth_aff = hand_example()
    before = anticipation_metrics(*anticipation_tables(anticipations, truth_sub, truth_aff, "1", "S", [7]), "1", "S")
    at_5 = anticipations[1]
    changed = tuple(
        Hypothesis(
            h.weight, np.r_[h.sub_activity[:2], [S["cleaning"]] * 4], np.r_[h.affordance[:2], [[A["cleaner"]]] * 4]
        )
        for h in at_5.hypotheses
    )
    anticipations[1] = Anticipation(at_5.session_id, at_5.method, at_5.segmentation, 5, 3.0, changed)
    after = anticipation_metrics(*anticipation_tables(anticipations, truth_sub, truth_aff, "1", "S", [7]), "1", "S")
    assert after == before


def _random_session(rng, n: int, n_objects: int, methods: int) -> tuple[list[Anticipation], np.ndarray, np.ndarray]:
    truth_sub = rng.choice([S["reaching"], S["moving"], NULL_SUB_ACTIVITY, -1], size=n, p=[0.4, 0.3, 0.2, 0.1])
    truth_sub = np.repeat(truth_sub[: n // 4], 4)[:n]  # runs of 4 frames
    truth_sub = np.r_[truth_sub, np.full(n - len(truth_sub), -1)]
    truth_aff = np.where(truth_sub[:, None] < 0, -1, rng.integers(0, 3, size=(n, n_objects)))
    anticipations = []
    for method in range(methods):
        for t in range(0, n, 5):
            for horizon_s, h in ((1.0, 3), (3.0, 9)):
                hyps = []
                for _ in range(int(rng.integers(1, 5))):
                    sub = rng.choice([S["reaching"], S["moving"], S["placing"]], size=h)
                    hyps.append(Hypothesis(float(rng.random()) + 0.01, sub, rng.integers(0, 3, size=(h, n_objects))))
                hyps.sort(key=lambda x: -x.weight)
                anticipations.append(Anticipation("s", f"m{method}", "heuristic", t, horizon_s, tuple(hyps)))
    return anticipations, truth_sub, truth_aff


def _per_frame(table: pa.Table, label: str, n_objects: int) -> dict[tuple, tuple[str, str | None]]:
    """(method, observed_until, horizon, rank, object, position) -> (label, truth) from the runs;
    fails on a position two runs cover."""
    out: dict[tuple, tuple[str, str | None]] = {}
    for r in table.to_pylist():
        for position in range(r["first_frame"], r["last_frame"] + 1):
            key = (
                r["method"],
                r["observed_until_frame"],
                r["horizon_s"],
                r["rank"],
                r.get("object_index", -1),
                position,
            )
            assert key not in out
            out[key] = (r[label], r["truth"])
    return out


def test_runs_reassemble_to_the_per_frame_labels_exactly():
    rng = np.random.default_rng(3)
    anticipations, truth_sub, truth_aff = _random_session(rng, 40, 2, 2)
    sub, obj = anticipation_tables(anticipations, truth_sub, truth_aff, "1", "S", [11, 12], k=3)
    expected_sub, expected_obj = {}, {}
    names = np.array([*SUB_ACTIVITIES, None], dtype=object)  # index -1: no truth
    affordance_names = np.array([*AFFORDANCES, None], dtype=object)
    for a in anticipations:
        for rank, h in enumerate(a.top(3)):
            for i, position in enumerate(a.future_positions()):
                truth = truth_sub[position] if position < len(truth_sub) else -1
                key = (a.method, a.observed_until, a.horizon_s, rank)
                expected_sub[(*key, -1, position)] = (SUB_ACTIVITIES[h.sub_activity[i]], names[truth])
                for o in range(2):
                    t = truth_aff[position, o] if position < len(truth_sub) else -1
                    expected_obj[(*key, o, position)] = (AFFORDANCES[h.affordance[i, o]], affordance_names[t])
    assert _per_frame(sub, "sub_activity", 2) == expected_sub
    assert _per_frame(obj, "affordance", 2) == expected_obj
    # runs are maximal: consecutive runs of one hypothesis differ in label or truth
    rows = sub.to_pylist()
    for a, b in zip(rows, rows[1:]):
        same = [a[k] == b[k] for k in ("method", "observed_until_frame", "horizon_s", "rank")]
        if all(same) and b["first_frame"] == a["last_frame"] + 1:
            assert (a["sub_activity"], a["truth"]) != (b["sub_activity"], b["truth"])


def test_metrics_agree_with_a_per_frame_count():
    rng = np.random.default_rng(5)
    anticipations, truth_sub, truth_aff = _random_session(rng, 60, 2, 2)
    got = anticipation_metrics(*anticipation_tables(anticipations, truth_sub, truth_aff, "1", "S", [1, 2]), "1", "S")
    rows = {
        (m, t, h, metric): (v, n)
        for m, t, h, metric, v, n in zip(
            got["method"], got["target"], got["horizon_s"], got["metric"], got["value"], got["n"]
        )
    }
    for method in ("m0", "m1"):
        for horizon_s in (1.0, 3.0):
            frames: dict[str, dict[str, list]] = {
                t: {"truth": [], "best": [], "top": [], "null": []} for t in ("sub_activity", "affordance")
            }
            for a in anticipations:
                if a.method != method or a.horizon_s != horizon_s:
                    continue
                for i, position in enumerate(a.future_positions()):
                    if position >= len(truth_sub) or truth_sub[position] < 0:
                        continue
                    null = truth_sub[position] == NULL_SUB_ACTIVITY
                    cells = [("sub_activity", truth_sub[position], [h.sub_activity[i] for h in a.top(3)])]
                    cells += [
                        ("affordance", truth_aff[position, o], [h.affordance[i, o] for h in a.top(3)]) for o in range(2)
                    ]
                    for target, truth, labels in cells:
                        f = frames[target]
                        f["truth"].append(truth), f["best"].append(labels[0]), f["null"].append(null)
                        f["top"].append(truth in labels)
            for target, f in frames.items():
                truth, best, top, null = (np.array(f[k]) for k in ("truth", "best", "top", "null"))
                for suffix, keep in (("", np.ones_like(null)), (NON_NULL_SUFFIX, ~null)):
                    scores = classification_scores(truth[keep], best[keep], len(SUB_ACTIVITIES) + len(AFFORDANCES))
                    expected = {**scores.as_dict(), "top3": top[keep].mean()}
                    for metric in ANTICIPATION_METRICS:
                        value, n = rows[(method, target, horizon_s, metric + suffix)]
                        assert value == pytest.approx(expected[metric]) and n == keep.sum(), (method, target, metric)


def test_tables_refuse_affordances_for_other_objects():
    anticipations, truth_sub, truth_aff = hand_example()
    with pytest.raises(ValueError, match=r"expected \(N,\) and \(N, 2\) for objects \[7, 8\]"):
        anticipation_tables(anticipations, truth_sub, truth_aff, "1", "S", [7, 8])
    wide = np.repeat(truth_aff, 2, axis=1)
    with pytest.raises(
        ValueError, match=r"m anticipation of s1 at frame 1: hypothesis 0 has affordances of shape \(6, 1\)"
    ):
        anticipation_tables(anticipations, truth_sub, wide, "1", "S", [7, 8])


def _next_segment_example():
    labeling = Labeling(
        "ground_truth",
        "ground_truth",
        "a",
        (4, 9),
        (
            SegmentLabel(1, 5, "reaching", ("reachable", "stationary")),
            SegmentLabel(6, 9, "moving", ("movable", "stationary")),
            SegmentLabel(10, 12, "null", ("stationary", "stationary")),
            SegmentLabel(13, 20, "placing", ("placeable", "stationary")),
        ),
    )
    predicted_sub = np.array([S["moving"], S["placing"], S["placing"]])
    predicted_aff = np.array(
        [[A["movable"], A["stationary"]], [A["movable"], A["stationary"]], [A["placeable"], A["movable"]]]
    )
    return next_segment_rows(
        labeling, predicted_sub, predicted_aff, method="markov", session_id="s1", fold="1", subject="Subject1"
    )


def test_next_segment_rows_and_metrics_by_hand():
    table = _next_segment_example()
    rows = [(r["segment"], r["target"], r["object_index"], r["predicted"], r["truth"]) for r in table.to_pylist()]
    assert rows[:4] == [
        (1, "sub_activity", -1, "moving", "moving"),
        (2, "sub_activity", -1, "placing", "null"),
        (3, "sub_activity", -1, "placing", "placing"),
        (1, "affordance", 0, "movable", "movable"),
    ]
    assert len(rows) == 3 + 3 * 2
    got = next_segment_metrics(table, "1", "Subject1")
    assert set(got["task"]) == {"next_segment"} and set(got["segmentation"]) == {"ground_truth"}
    assert set(got["horizon_s"]) == {None}
    values = {(t, m): (v, n) for t, m, v, n in zip(got["target"], got["metric"], got["value"], got["n"])}
    # sub-activity: moving (P 1, R 1), placing (P 1/2, R 1), null (P 0, R 0)
    assert values[("sub_activity", "micro_pr")] == (pytest.approx(2 / 3), 3)
    assert values[("sub_activity", "macro_precision")][0] == pytest.approx(0.5)
    assert values[("sub_activity", "macro_recall")][0] == pytest.approx(2 / 3)
    assert values[("sub_activity", "macro_f1")][0] == pytest.approx((1 + 2 / 3) / 3)
    # affordance: 4 of 6 right (segment 2 object 0 placeable->movable, segment 3 object 1 stationary->movable)
    assert values[("affordance", "micro_pr")] == (pytest.approx(4 / 6), 6)


def test_a_segment_not_anticipated_gets_no_next_segment_rows():
    labeling = Labeling(
        "ground_truth",
        "ground_truth",
        "a",
        (4,),
        tuple(SegmentLabel(5 * i + 1, 5 * i + 5, "reaching", ("reachable",)) for i in range(3)),
    )
    table = next_segment_rows(
        labeling, np.array([-1, 0]), np.array([[-1], [2]]), method="markov", session_id="s1", fold="1", subject="S"
    )
    assert [(r["segment"], r["target"], r["predicted"]) for r in table.to_pylist()] == [
        (2, "sub_activity", "reaching"),
        (2, "affordance", "reachable"),
    ]


def test_next_segment_rows_refuse_a_wrong_count():
    labeling = Labeling(
        "ground_truth", "ground_truth", "a", (4,), (SegmentLabel(1, 5, "reaching", ("reachable",)),) * 3
    )
    with pytest.raises(
        ValueError, match=r"markov next-segment labels of s1: shapes \(1,\) and \(1, 1\), expected \(2,\)"
    ):
        next_segment_rows(
            labeling, np.array([0]), np.array([[0]]), method="markov", session_id="s1", fold="1", subject="S"
        )


def write_anticipate_output(folder, methods=("markov", "chance")) -> None:
    """The anticipate step's three files for the hand example, one copy per method."""
    subs, objs = [], []
    for method in methods:
        anticipations, truth_sub, truth_aff = hand_example(method)
        sub, obj = anticipation_tables(anticipations, truth_sub, truth_aff, "1", "Subject1", [7])
        subs.append(sub)
        objs.append(obj)
    folder.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.concat_tables(subs), folder / ANTICIPATIONS_FILE)
    pq.write_table(pa.concat_tables(objs), folder / OBJECT_ANTICIPATIONS_FILE)
    pq.write_table(_next_segment_example(), folder / NEXT_SEGMENT_FILE)


def run_evaluate_anticipation(tmp_path):
    """The step's function on a fold whose anticipate output is the hand example."""
    write_anticipate_output(tmp_path / "anticipate")
    ctx = StepContext(
        step="evaluate_anticipation",
        target="1",
        params={},
        inputs={"anticipations": tmp_path / "anticipate"},
        out_dir=tmp_path / "out",
        fold=Fold("1", "Subject1", ("Subject3",), ("Subject1",)),
    )
    facts = evaluate_anticipation.run(ctx)
    return facts, pq.read_table(tmp_path / "out" / evaluate_anticipation.METRICS_FILE)


def test_the_step_writes_anticipation_and_next_segment_metrics(tmp_path):
    facts, table = run_evaluate_anticipation(tmp_path)
    assert table.schema == METRICS_SCHEMA
    rows = table.to_pylist()
    assert facts == {"rows": len(rows)} == {"rows": 2 * 2 * 10 + 2 * 4}
    top3 = {r["method"]: r["value"] for r in rows if r["metric"] == "top3" and r["target"] == "sub_activity"}
    assert top3 == {"markov": pytest.approx(5 / 8), "chance": pytest.approx(5 / 8)}
    assert {(r["fold"], r["subject"]) for r in rows} == {("1", "Subject1")}
    next_segment = [r for r in rows if r["task"] == "next_segment"]
    assert {r["horizon_s"] for r in next_segment} == {None} and all(not math.isnan(r["value"]) for r in rows)
