"""The engine on toy steps: keys, early cutoff, failures, store commits, ledger, executors."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import pytest

from pipeline.engine.digests import DigestCache
from pipeline.engine.executors import open_executor
from pipeline.engine.explain import CACHED, STALE, WAITS, plan
from pipeline.engine.graph import expand
from pipeline.engine.keys import cache_key, ingredients
from pipeline.engine.ledger import Ledger
from pipeline.engine.runner import Progress, Runner
from pipeline.engine.step import SOURCE, Input, SessionRef, Step
from pipeline.engine.store import MANIFEST, Store
from stages.errors import InputError, UsageError


def shout(ctx):
    text = (ctx.inputs["src"] / f"{ctx.target}.txt").read_text()
    if text.startswith("corrupt"):
        raise InputError(ctx.inputs["src"] / f"{ctx.target}.txt", 1, "corrupt text", "a greeting")
    ctx.output("out.txt").write_text(text.upper() * ctx.params["times"])


def measure(ctx):
    text = (ctx.inputs["loud"] / "out.txt").read_text()
    ctx.output("len.txt").write_text(f"{len(text)} {ctx.params['unit']}")


def total(ctx):
    n = sum(int((p / "len.txt").read_text().split()[0]) for p in ctx.inputs["lengths"].values())
    ctx.output("total.txt").write_text(str(n))


def crash(ctx):
    if ctx.target == "s1":
        os._exit(3)  # the worker process dies, as under the OOM killer
    ctx.output("out.txt").write_text("ok")


def toy_steps(shout_version: int = 1) -> list[Step]:
    return [
        Step(
            "shout",
            shout_version,
            "session",
            shout,
            params={"times": 2},
            inputs=(Input("src", SOURCE),),
            outputs=("out.txt",),
        ),
        Step(
            "measure",
            1,
            "session",
            measure,
            params={"unit": "chars"},
            inputs=(Input("loud", "shout"),),
            outputs=("len.txt",),
        ),
        Step("total", 1, "fold", total, inputs=(Input("lengths", "measure", "train"),), outputs=("total.txt",)),
    ]


class Toy:
    """A tiny world: three sessions (subjects 1, 1, 3) as text files, a store and a ledger."""

    def __init__(self, root: Path):
        self.root = root
        self.src = root / "src"
        self.src.mkdir(parents=True, exist_ok=True)
        for i, text in enumerate(("hello", "bonjour", "hej")):
            (self.src / f"s{i}.txt").write_text(text)
        self.sessions = [
            SessionRef(f"s{i}", "toy", subject, "", self.src, (self.src / f"s{i}.txt",))
            for i, subject in enumerate("113")
        ]
        self.store = Store(root / "cache")
        self.ledger = Ledger(root / "runs")

    def graph(self, params=None, steps=None, **kw):
        return expand(steps or toy_steps(), self.sessions, params or {}, **kw)

    def run(self, params=None, steps=None, executor="serial", jobs=1, **kw):
        graph = self.graph(params, steps, **kw)
        record = self.ledger.start("test", executor, jobs, "test")
        with open_executor(executor, jobs) as ex:
            summary = Runner(
                graph,
                self.store,
                DigestCache(self.root / "digests.json"),
                record,
                Progress(graph.instances, None),
                1 if executor == "serial" else 2 * jobs,
            ).run(ex)
        return {o.id: o.status for o in summary.outcomes}, summary

    def plan(self, params=None, steps=None):
        return plan(self.graph(params, steps), self.store, DigestCache(self.root / "digests.json"))[0]


def ran(statuses) -> set:
    return {iid for iid, s in statuses.items() if s == "ran"}


@pytest.fixture
def toy(tmp_path) -> Toy:
    return Toy(tmp_path)


def test_expansion_per_session_and_fold(toy):
    graph = toy.graph()
    assert list(graph.instances) == [
        ("shout", "s0"),
        ("shout", "s1"),
        ("shout", "s2"),
        ("measure", "s0"),
        ("measure", "s1"),
        ("measure", "s2"),
        ("total", "fold-1"),
        ("total", "fold-3"),
    ]
    # fold-1 holds out subject 1: it trains on s2 only
    assert graph.instances[("total", "fold-1")].deps == (("measure", "s2"),)
    assert list(toy.graph(until="shout").instances) == [("shout", "s0"), ("shout", "s1"), ("shout", "s2")]
    assert [i[1] for i in toy.graph(session_glob="s[01]").instances if i[0] == "shout"] == ["s0", "s1"]


def test_second_run_is_all_cached_and_plan_agrees(toy):
    first, _ = toy.run()
    assert set(first.values()) == {"ran"}
    second, _ = toy.run()
    assert set(second.values()) == {"cached"}
    assert {i.state for i in toy.plan()} == {CACHED}


def test_parameter_change_reruns_that_step_and_dependents(toy):
    toy.run()
    params = {"measure": {"unit": "letters"}}
    items = {i.id: i for i in toy.plan(params)}
    assert items[("shout", "s0")].state == CACHED
    assert items[("measure", "s0")].state == STALE
    assert items[("measure", "s0")].reasons == ("parameter unit: 'chars' -> 'letters'",)
    assert items[("total", "fold-1")].state == WAITS
    statuses, _ = toy.run(params)
    assert ran(statuses) == {("measure", s) for s in ("s0", "s1", "s2")} | {("total", "fold-1"), ("total", "fold-3")}


def test_unknown_parameter_is_a_usage_error(toy):
    with pytest.raises(UsageError, match="unknown parameter colour"):
        toy.graph({"shout": {"colour": "red"}})


def test_touch_reruns_nothing_and_content_change_reruns_one_chain(toy):
    toy.run()
    path = toy.src / "s1.txt"
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 5_000_000_000))
    statuses, _ = toy.run()
    assert ran(statuses) == set()
    path.write_text("salut")
    reasons = {i.id: i.reasons for i in toy.plan()}
    assert reasons[("shout", "s1")] == ("input src changed",)
    statuses, _ = toy.run()
    # s1 is subject 1: only fold-3 trains on it
    assert ran(statuses) == {("shout", "s1"), ("measure", "s1"), ("total", "fold-3")}


def test_early_cutoff_version_bump_with_same_bytes(toy):
    toy.run()
    items = {i.id: i for i in toy.plan(steps=toy_steps(shout_version=2))}
    assert items[("shout", "s0")].reasons == ("version 1 -> 2",)
    statuses, _ = toy.run(steps=toy_steps(shout_version=2))
    assert ran(statuses) == {("shout", s) for s in ("s0", "s1", "s2")}
    assert all(statuses[("measure", s)] == "cached" for s in ("s0", "s1", "s2"))


def test_failure_is_isolated_and_recorded(toy):
    (toy.src / "s1.txt").write_text("corrupt!")
    statuses, summary = toy.run()
    assert statuses[("shout", "s1")] == "failed"
    assert statuses[("measure", "s1")] == "failed"
    assert statuses[("total", "fold-3")] == "failed"  # trains on s1
    assert statuses[("total", "fold-1")] == "ran"
    assert statuses[("measure", "s0")] == "ran"
    errors = {(r["step"], r["target"]): r["error"] for r in toy.ledger.steps() if r["status"] == "failed"}
    assert "s1.txt:1: corrupt text (expected a greeting)" in errors[("shout", "s1")]
    assert errors[("measure", "s1")] == "not run: upstream shout s1 failed"
    assert summary.line() == "8 steps: 5 ran, 0 cached, 3 failed"
    assert not list((toy.store.root / "shout").glob(".tmp-*"))


def test_store_never_reads_a_folder_without_manifest_and_loser_discards(toy):
    store = toy.store
    key = cache_key(ingredients("shout", "x", 1, {}, {}))
    half = store.entry_path("shout", key)
    half.mkdir(parents=True)
    (half / "out.txt").write_text("half")
    assert store.lookup("shout", key) is None
    first = store.new_temp("shout", key)
    (first / "out.txt").write_text("A")
    winner = store.commit(first, "shout", key, {"ingredients": {}})
    assert (winner.path / "out.txt").read_text() == "A"
    second = store.new_temp("shout", key)
    (second / "out.txt").write_text("A")
    again = store.commit(second, "shout", key, {"ingredients": {}})
    assert again.path == winner.path and not second.exists()
    assert json.loads((winner.path / MANIFEST).read_text())["outputs"]["out.txt"]["size"] == 1


def test_sweep_removes_only_dead_writers_temporaries(toy):
    store = toy.store
    mine = store.new_temp("shout", "a" * 64)
    dead = mine.with_name(mine.name.replace(f"-{os.getpid()}-", "-999999999-"))
    dead.mkdir()
    assert store.sweep() == 1
    assert mine.exists() and not dead.exists()


def test_run_ids_increase_and_never_collide(toy):
    ids: list[int] = []
    threads = [
        threading.Thread(target=lambda: ids.append(toy.ledger.start("t", "serial", 1, "x").run_id)) for _ in range(8)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(ids) == list(range(1, 9))
    assert toy.ledger.start("t", "serial", 1, "x").run_id == 9


def test_digests_are_read_once_per_stat(toy, monkeypatch):
    import pipeline.engine.digests as digests

    calls = []
    real = digests.sha256_file
    monkeypatch.setattr(digests, "sha256_file", lambda p: calls.append(p) or real(p))
    cache = DigestCache(toy.root / "d.json")
    a = cache.file(toy.src / "s0.txt")
    cache.save()
    again = DigestCache(toy.root / "d.json")
    assert again.file(toy.src / "s0.txt") == a and len(calls) == 1


def outputs(store: Store) -> dict[str, bytes]:
    return {
        str(p.relative_to(store.root)): p.read_bytes()
        for p in sorted(store.root.rglob("*"))
        if p.is_file() and p.name != MANIFEST
    }


def test_process_pool_matches_serial(tmp_path):
    serial, pool = Toy(tmp_path / "a"), Toy(tmp_path / "b")
    serial.run()
    pool.run(executor="process", jobs=2)
    assert outputs(serial.store) == outputs(pool.store)


@pytest.mark.slow
def test_dask_local_cluster_matches_serial(tmp_path):
    pytest.importorskip("distributed")
    serial, dask = Toy(tmp_path / "a"), Toy(tmp_path / "b")
    serial.run()
    statuses, _ = dask.run(executor="dask", jobs=2)
    assert set(statuses.values()) == {"ran"}
    assert outputs(serial.store) == outputs(dask.store)


def test_later_steps_go_first(toy):
    """Depth first: with one task in flight, a session's chain finishes before the next starts."""
    toy.run()
    order = [(r["step"], r["target"]) for r in toy.ledger.steps()]
    assert order[:3] == [("shout", "s0"), ("measure", "s0"), ("shout", "s1")]


def test_a_dying_worker_fails_its_instance_not_the_run(toy):
    steps = [Step("crash", 1, "session", crash, inputs=(Input("src", SOURCE),), outputs=("out.txt",))]
    statuses, summary = toy.run(steps=steps, executor="process", jobs=2)
    assert statuses == {("crash", "s0"): "ran", ("crash", "s1"): "failed", ("crash", "s2"): "ran"}
    errors = {o.id: o.error for o in summary.outcomes if o.error}
    assert errors[("crash", "s1")].startswith("worker failed: BrokenProcessPool")


def test_explain_names_each_kind_of_ingredient():
    from pipeline.engine.explain import differences

    before = ingredients("frames", "s0", 1, {"a": 1}, {"session": "x", "many": {"s0": "1", "s1": "2"}})
    now = {
        **before,
        "version": 2,
        "params": {"a": 2},
        "inputs": {"session": "y", "many": {"s0": "1", "s1": "3"}},
        "schema_version": before["schema_version"] + 1,
        "env": {**before["env"], "numpy": "9.9"},
    }
    assert differences(before, now) == [
        "version 1 -> 2",
        "parameter a: 1 -> 2",
        "input many changed for 1 sessions (s1)",
        "input session changed",
        f"schema version {before['schema_version']} -> {now['schema_version']}",
        f"environment numpy {before['env']['numpy']} -> 9.9",
    ]
    assert cache_key(before) != cache_key(now) and cache_key(before) == cache_key(json.loads(json.dumps(before)))


def test_status_warns_when_code_changes_under_the_same_version(toy, tmp_path, monkeypatch):
    from pipeline.engine import keys
    from pipeline.engine.explain import code_warnings

    module = tmp_path / "toy_code.py"
    module.write_text("VALUE = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    steps = [
        Step(
            "shout",
            1,
            "session",
            shout,
            params={"times": 2},
            inputs=(Input("src", SOURCE),),
            outputs=("out.txt",),
            code=("toy_code",),
        )
    ]
    toy.run(steps=steps)
    graph = toy.graph(steps=steps)
    entries = plan(graph, toy.store, DigestCache(None))[1]
    assert code_warnings(graph, entries) == []
    module.write_text("VALUE = 2\n")
    keys.code_digest.cache_clear()
    (warning,) = code_warnings(graph, entries)
    assert warning.startswith(
        "shout: the source of toy_code changed since 3 cached entries were written, but its version is still 1"
    )
