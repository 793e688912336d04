"""A step's check: called once over all its instances, from what their inputs recorded, before any
of them runs; a refusal fails the instances it names with one message and the rest still run."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.engine.digests import DigestCache
from pipeline.engine.executors import open_executor
from pipeline.engine.graph import expand
from pipeline.engine.ledger import Ledger
from pipeline.engine.runner import Progress, Runner
from pipeline.engine.step import SOURCE, Input, NotRunnable, SessionRef, Step
from pipeline.engine.store import Store
from stages.errors import InputError

SEEN: list[list[tuple[str, dict]]] = []  # what each call of `words_needed` got


def read(ctx):
    path = ctx.inputs["src"] / f"{ctx.target}.txt"
    text = path.read_text()
    if text == "corrupt":
        raise InputError(path, 1, "corrupt text")
    ctx.output("text.txt").write_text(text)
    return {"words": len(text.split())}


def count(ctx):
    ctx.output("n.txt").write_text(str(len((ctx.inputs["text"] / "text.txt").read_text().split())))


def words_needed(ready):
    SEEN.append([(r.target, r.facts) for r in ready])
    empty = [r.target for r in ready if r.facts["text"]["words"] == 0]
    if empty:
        raise NotRunnable(f"count needs words; {len(empty)} sessions have none", empty)


def steps() -> list[Step]:
    return [
        Step("read", 1, "session", read, inputs=(Input("src", SOURCE),), outputs=("text.txt",)),
        Step("count", 1, "session", count, inputs=(Input("text", "read"),), outputs=("n.txt",), check=words_needed),
        Step("total", 1, "global", count, inputs=(Input("counts", "count", "all"),), outputs=("n.txt",)),
    ]


def run(root: Path, texts: dict[str, str]):
    src = root / "src"
    src.mkdir(exist_ok=True)
    for name, text in texts.items():
        (src / f"{name}.txt").write_text(text)
    sessions = [SessionRef(name, "toy", "1", "", src, (src / f"{name}.txt",)) for name in texts]
    graph = expand(steps(), sessions, {})
    record = Ledger(root / "runs").start("test", "serial", 1, "test")
    SEEN.clear()
    with open_executor("serial") as ex:
        runner = Runner(
            graph, Store(root / "cache"), DigestCache(root / "digests.json"), record, Progress(graph.instances, None)
        )
        summary = runner.run(ex)
    return {o.id: (o.status, o.error) for o in summary.outcomes}, summary


@pytest.mark.parametrize("runs", [1, 2], ids=["fresh", "cached upstream"])
def test_check_sees_every_instance_once_and_refuses_with_one_message(tmp_path, runs) -> None:
    texts = {"a": "two words", "b": "", "c": "three more words", "d": ""}
    for _ in range(runs):  # the second time, `read` is cached: its facts come from the manifests
        outcomes, summary = run(tmp_path, texts)
    assert SEEN == [[(t, {"text": {"words": len(texts[t].split())}}) for t in "abcd"]]
    assert outcomes[("read", "a")][0] == ("ran" if runs == 1 else "cached")
    assert outcomes[("count", "a")][0] == outcomes[("count", "c")][0] == ("ran" if runs == 1 else "cached")
    message = "count needs words; 2 sessions have none"
    assert outcomes[("count", "b")] == outcomes[("count", "d")] == ("failed", message)
    assert outcomes[("total", "all")] == ("failed", "not run: upstream count b failed")
    assert summary.failure_lines() == [f"failed: count (2 instances): {message}"]


def test_no_instance_of_a_checked_step_runs_before_the_check(tmp_path) -> None:
    outcomes, _ = run(tmp_path, {"a": "x", "b": "", "c": "y"})
    order = list(outcomes)
    first_count = min(order.index(("count", t)) for t in "ac")
    assert all(order.index(("read", t)) < first_count for t in "abc")


def test_an_upstream_failure_is_not_shown_to_the_check(tmp_path) -> None:
    outcomes, summary = run(tmp_path, {"a": "fine words", "b": "corrupt"})
    assert SEEN == [[("a", {"text": {"words": 2}})]]
    assert outcomes[("count", "a")][0] == "ran"
    assert outcomes[("count", "b")] == ("failed", "not run: upstream read b failed")
    assert [line.split(":")[0] for line in summary.failure_lines()] == ["failed"]
    assert "corrupt text" in summary.failure_lines()[0]
