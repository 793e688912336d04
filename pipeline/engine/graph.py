"""Expansion: steps x sessions x folds -> step instances, in topological order.

An instance is one execution unit with one cache entry: (step, target) where the target is a
session id, a fold name, or "all" for a global step. Its dependencies are the upstream instances
its inputs name; SOURCE inputs resolve to the session's producer instance (a simulated video)
or to files on disk; a per-session step's `sessions="fold"` input resolves to the instance of
the fold that tests the session.
"""

from __future__ import annotations

import fnmatch
import graphlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from pipeline.engine.step import SOURCE, Fold, Input, SessionRef, Step
from schemas.vocab import UNKNOWN_SUBJECT

GLOBAL_TARGET = "all"

InstanceId = tuple[str, str]  # (step name, target)


@dataclass(frozen=True)
class SourceFiles:
    """A SOURCE input read straight from disk."""

    root: Path
    files: tuple[Path, ...]


@dataclass(frozen=True)
class ResolvedInput:
    """An input bound to concrete upstream instances (`many`: keyed by session) or to files."""

    input: Input
    instances: tuple[InstanceId, ...] = ()
    many: bool = False
    files: SourceFiles | None = None


@dataclass
class Instance:
    step: Step
    target: str
    params: dict[str, Any]
    inputs: tuple[ResolvedInput, ...]
    session: SessionRef | None = None
    fold: Fold | None = None
    deps: tuple[InstanceId, ...] = field(default=())

    @property
    def id(self) -> InstanceId:
        return (self.step.name, self.target)


@dataclass
class Graph:
    instances: dict[InstanceId, Instance]  # in topological order
    sessions: tuple[SessionRef, ...]

    def dependents(self) -> dict[InstanceId, list[InstanceId]]:
        out: dict[InstanceId, list[InstanceId]] = {i: [] for i in self.instances}
        for inst in self.instances.values():
            for d in inst.deps:
                out[d].append(inst.id)
        return out

    def of_step(self, name: str) -> list[Instance]:
        return [i for i in self.instances.values() if i.step.name == name]


def step_order(steps: Iterable[Step], producers: set[str]) -> list[Step]:
    """Steps in dependency order (a SOURCE reader after the steps that produce sources)."""
    by_name = {s.name: s for s in steps}
    sorter: graphlib.TopologicalSorter = graphlib.TopologicalSorter()
    for s in by_name.values():
        upstream = [u for i in s.inputs for u in (sorted(producers & set(by_name)) if i.step == SOURCE else [i.step])]
        for u in upstream:
            if u not in by_name:
                raise ValueError(f"step {s.name} reads {u}, which is not declared")
        for i in s.inputs:
            if i.sessions == "fold" and (s.expand != "session" or i.step == SOURCE or by_name[i.step].expand != "fold"):
                raise ValueError(
                    f"step {s.name}: input {i.name} (sessions='fold') is for a per-session step reading a per-fold step"
                )
        sorter.add(s.name, *upstream)
    return [by_name[n] for n in sorter.static_order()]


def ancestors(steps: list[Step], until: str, producers: set[str]) -> set[str]:
    """`until` and every step it needs; a SOURCE input needs the steps that produce sources."""
    by_name = {s.name: s for s in steps}
    if until not in by_name:
        from stages.errors import UsageError

        raise UsageError(f"--until {until}: no such step (steps: {', '.join(by_name)})")
    keep, todo = set(), [until]
    while todo:
        name = todo.pop()
        if name in keep:
            continue
        keep.add(name)
        for i in by_name[name].inputs:
            todo.extend(producers if i.step == SOURCE else [i.step])
    return keep


def fold_name(subject: str | None) -> str:
    """The name of the fold that tests a session of `subject` (UNKNOWN_SUBJECT's when it has none)."""
    return f"fold-{subject or UNKNOWN_SUBJECT}"


def leave_one_subject_out(sessions: Iterable[SessionRef]) -> list[Fold]:
    """One fold per training subject, then one per evaluation-only subject (e.g. "fold-robot":
    its sessions tested by a model of every training session, when there are any). A session
    whose subject is unknown (an `mcap:` source's: discovery does not open the file) was never
    training data, so it is tested the same way, as a session of UNKNOWN_SUBJECT (fold-unknown)."""
    sessions = [s if s.subject else replace(s, subject=UNKNOWN_SUBJECT, evaluation_only=True) for s in sessions]
    training = [s for s in sessions if not s.evaluation_only]
    subjects = sorted({s.subject for s in training})
    evaluation_subjects = sorted({s.subject for s in sessions if s.evaluation_only})
    shared = sorted(set(subjects) & set(evaluation_subjects))
    if shared:
        from stages.errors import UsageError

        raise UsageError(
            f"subject {shared[0]} has both training and evaluation-only sessions "
            "(expected robot logs under a subject of their own)"
        )
    folds = [
        Fold(
            name=fold_name(subject),
            test_subject=subject,
            train=tuple(s.session_id for s in training if s.subject != subject),
            test=tuple(s.session_id for s in training if s.subject == subject),
        )
        for subject in subjects
    ]
    return folds + [
        Fold(
            name=fold_name(subject),
            test_subject=subject,
            train=tuple(s.session_id for s in training),
            test=tuple(s.session_id for s in sessions if s.evaluation_only and s.subject == subject),
        )
        for subject in (evaluation_subjects if training else [])  # no model without training sessions
    ]


def expand(
    steps: Iterable[Step],
    sessions: Iterable[SessionRef],
    params: Mapping[str, Mapping[str, Any]],
    until: str | None = None,
    session_glob: str | None = None,
) -> Graph:
    """Instances of every step (or of `until` and what it needs) over the selected sessions.

    `params` is the workspace's {step name: {parameter: value}}.
    """
    chosen = [s for s in sessions if session_glob is None or fnmatch.fnmatchcase(s.session_id, session_glob)]
    producers = {s.producer for s in chosen if s.producer}
    ordered = step_order(steps, producers)
    if until is not None:
        keep = ancestors(ordered, until, producers)
        ordered = [s for s in ordered if s.name in keep]
    folds = leave_one_subject_out(chosen)
    instances: dict[InstanceId, Instance] = {}
    for step in ordered:
        resolved_params = step.resolve_params(params.get(step.name, {}))
        if step.expand == "session":
            for session in chosen:
                if step.applies_to(session):
                    add(instances, step, session.session_id, resolved_params, chosen, folds, session=session)
        elif step.expand == "fold":
            for fold in folds:
                add(instances, step, fold.name, resolved_params, chosen, folds, fold=fold)
        else:
            add(instances, step, GLOBAL_TARGET, resolved_params, chosen, folds)
    return Graph(instances=instances, sessions=tuple(chosen))


def add(
    instances: dict[InstanceId, Instance],
    step: Step,
    target: str,
    params: dict[str, Any],
    sessions: list[SessionRef],
    folds: list[Fold],
    session: SessionRef | None = None,
    fold: Fold | None = None,
) -> None:
    resolved = []
    for inp in step.inputs:
        r = resolve_input(instances, step, inp, sessions, folds, session, fold)
        if r is None:  # the upstream step does not apply to this session
            if inp.optional:
                continue
            return
        resolved.append(r)
    deps = tuple(dict.fromkeys(d for r in resolved for d in r.instances))
    instances[(step.name, target)] = Instance(step, target, params, tuple(resolved), session, fold, deps)


def resolve_input(
    instances: dict[InstanceId, Instance],
    step: Step,
    inp: Input,
    sessions: list[SessionRef],
    folds: list[Fold],
    session: SessionRef | None,
    fold: Fold | None,
) -> ResolvedInput | None:
    if inp.sessions == "fold":  # a per-session step reading what the fold testing it found
        if session is None:
            raise ValueError(
                f"step {step.name}: input {inp.name} reads sessions='fold', which needs a per-session step"
            )
        testing = next((f for f in folds if session.session_id in f.test), None)
        if testing is None:  # a session in no fold
            return None
        iid = (inp.step, testing.name)
        return ResolvedInput(inp, instances=(iid,)) if iid in instances else None
    if inp.sessions == "same" and fold is not None:  # a per-fold step reading the same fold's instance
        iid = (inp.step, fold.name)
        return ResolvedInput(inp, instances=(iid,)) if iid in instances else None
    if inp.sessions == "same":
        if session is None:
            raise ValueError(f"step {step.name}: input {inp.name} needs sessions='all', 'train' or 'test'")
        if inp.step == SOURCE:
            if session.producer is not None:
                return ResolvedInput(inp, instances=((session.producer, session.session_id),))
            if session.root is None:
                raise ValueError(f"session {session.session_id} has neither source files nor a producer")
            return ResolvedInput(inp, files=SourceFiles(session.root, session.files))
        iid = (inp.step, session.session_id)
        return ResolvedInput(inp, instances=(iid,)) if iid in instances else None
    if inp.step == SOURCE:
        raise ValueError(f"step {step.name}: SOURCE inputs are per session")
    if inp.sessions == "all":
        ids = [s.session_id for s in sessions]
    elif fold is None:
        raise ValueError(
            f"step {step.name}: input {inp.name} selects {inp.sessions} sessions but the step is not per fold"
        )
    else:
        ids = list(fold.train if inp.sessions == "train" else fold.test)
    found = tuple((inp.step, sid) for sid in ids if (inp.step, sid) in instances)
    return ResolvedInput(inp, instances=found, many=True)
