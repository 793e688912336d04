"""The engine's `sessions="fold"` input: a per-session step reading the per-fold instance whose
test sessions include its session (toy steps, as in test_engine_core)."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.engine.digests import DigestCache
from pipeline.engine.executors import open_executor
from pipeline.engine.explain import STALE, plan
from pipeline.engine.graph import expand
from pipeline.engine.ledger import Ledger
from pipeline.engine.runner import Progress, Runner
from pipeline.engine.step import SOURCE, Input, SessionRef, Step
from pipeline.engine.store import Store


def copy_text(ctx):
    ctx.output("text.txt").write_text((ctx.inputs["src"] / f"{ctx.target}.txt").read_text())


def tally(ctx):
    """Per fold: one line per test session, `<session> <length>` (lengths modulo `mod`)."""
    lines = [
        f"{sid} {len((p / 'text.txt').read_text()) % ctx.params['mod']}"
        for sid, p in sorted(ctx.inputs["tested"].items())
    ]
    ctx.output("tally.txt").write_text("\n".join(lines) + "\n")


def own_line(ctx):
    """Per session: its own line of the tally of the fold that tests it."""
    lines = (ctx.inputs["tally"] / "tally.txt").read_text().splitlines()
    ctx.output("mine.txt").write_text(next(line for line in lines if line.split()[0] == ctx.target))


def steps(mod: int = 100) -> list[Step]:
    return [
        Step("copy", 1, "session", copy_text, inputs=(Input("src", SOURCE),), outputs=("text.txt",)),
        Step(
            "tally",
            1,
            "fold",
            tally,
            params={"mod": mod},
            inputs=(Input("tested", "copy", "test"),),
            outputs=("tally.txt",),
        ),
        Step("mine", 1, "session", own_line, inputs=(Input("tally", "tally", "fold"),), outputs=("mine.txt",)),
    ]


class World:
    """Four sessions: subjects 1, 1 and 3, and one whose subject is unknown (fold-unknown tests it)."""

    def __init__(self, root: Path):
        self.root = root
        src = root / "src"
        src.mkdir(parents=True)
        self.src = src
        texts = {"a": "hello", "b": "bonjour", "c": "hej", "d": "ciao"}
        for sid, text in texts.items():
            (src / f"{sid}.txt").write_text(text)
        self.sessions = [
            SessionRef(sid, "toy", subject, "", src, (src / f"{sid}.txt",))
            for sid, subject in zip(texts, ("1", "1", "3", ""))
        ]
        self.store = Store(root / "cache")
        self.ledger = Ledger(root / "runs")
        self.digests = root / "digests.json"

    def run(self, step_list: list[Step]) -> dict:
        graph = expand(step_list, self.sessions, {})
        record = self.ledger.start("test", "serial", 1, "test")
        runner = Runner(graph, self.store, DigestCache(self.digests), record, Progress(graph.instances, None))
        with open_executor("serial", 1) as ex:
            summary = runner.run(ex)
        return {o.id: o.status for o in summary.outcomes}, summary


@pytest.fixture
def world(tmp_path) -> World:
    return World(tmp_path)


def test_each_session_reads_the_fold_that_tests_it(world: World) -> None:
    graph = expand(steps(), world.sessions, {})
    assert graph.instances[("mine", "a")].deps == (("tally", "fold-1"),)
    assert graph.instances[("mine", "b")].deps == (("tally", "fold-1"),)
    assert graph.instances[("mine", "c")].deps == (("tally", "fold-3"),)
    assert graph.instances[("mine", "d")].deps == (("tally", "fold-unknown"),)  # subject unknown: every subject's
    assert set(expand(steps(), world.sessions, {}, until="mine").instances) == set(graph.instances)


def test_the_step_gets_the_fold_entry_and_keys_follow_its_bytes(world: World) -> None:
    statuses, summary = world.run(steps())
    assert set(statuses.values()) == {"ran"}
    assert (summary.entries[("mine", "c")].path / "mine.txt").read_text() == "c 3"
    assert (summary.entries[("mine", "b")].path / "mine.txt").read_text() == "b 7"
    # a change in subject 3's session reruns its fold and that fold's sessions only
    (world.src / "c.txt").write_text("hallo")
    statuses, summary = world.run(steps())
    assert {iid for iid, s in statuses.items() if s == "ran"} == {("copy", "c"), ("tally", "fold-3"), ("mine", "c")}
    assert (summary.entries[("mine", "c")].path / "mine.txt").read_text() == "c 5"


def test_early_cutoff_through_a_fold_input(world: World) -> None:
    world.run(steps())
    # mod 1000 instead of 100: the tallies rerun, write the same bytes, and stop there
    items = {
        i.id: i for i in plan(expand(steps(mod=1000), world.sessions, {}), world.store, DigestCache(world.digests))[0]
    }
    assert items[("tally", "fold-1")].state == STALE and items[("tally", "fold-1")].reasons == (
        "parameter mod: 100 -> 1000",
    )
    statuses, _ = world.run(steps(mod=1000))
    assert statuses[("tally", "fold-1")] == "ran"
    assert all(statuses[("mine", s)] == "cached" for s in "abc")


def test_a_fold_input_outside_a_per_session_step_is_refused(world: World) -> None:
    per_fold = Step("bad", 1, "fold", own_line, inputs=(Input("tally", "tally", "fold"),), outputs=("mine.txt",))
    with pytest.raises(ValueError, match="sessions='fold'"):
        expand([*steps()[:2], per_fold], world.sessions, {})
    from_session_step = Step(
        "bad", 1, "session", own_line, inputs=(Input("tally", "copy", "fold"),), outputs=("mine.txt",)
    )
    with pytest.raises(ValueError, match="sessions='fold'"):
        expand([*steps()[:2], from_session_step], world.sessions, {})
