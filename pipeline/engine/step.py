"""Step declarations.

A step is declared once, as data: a name, an explicit integer version (bump it when the step's
code changes what it writes; the version, not a hash of the source, decides), the parameters it
reads with their defaults (only these enter its key), its inputs, the outputs its function must
create, and how it expands: once per session, once per fold, or once globally.

The step's function is plain: `func(ctx: StepContext) -> dict | None` reads `ctx.inputs` and
`ctx.params` and writes its declared outputs into `ctx.out_dir`; the dict it may return holds
small facts learnt on the way (a session's subject read from its file), kept in the manifest
and used to name published results. It knows nothing of keys, caches or
executors, and it must be a module-level function (executors pickle it by reference).
A fact named DAMAGE_FACT says its input was damaged and read as far as valid; a strict run
refuses such an entry, fresh or cached, without it entering the key (`atcrf run --strict`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from stages.errors import MissingInputError

Expansion = Literal["session", "fold", "global"]

# Input.step value meaning "the session's own source files" (or, for a session a producer step
# makes, such as a simulated video, that producer's output).
SOURCE = "source"

# The fact a step returns, with a one-line account of what was lost, when its input was damaged.
DAMAGE_FACT = "damage"

# Which sessions an input covers: "same" (the same session, or for a per-fold step the same
# fold), "all", a fold's "train" or "test" sessions, or "fold" (for a per-session step: the
# instance of the per-fold step whose fold tests this session).
Selection = Literal["same", "all", "train", "test", "fold"]


@dataclass(frozen=True)
class Input:
    """`name` is what the function sees in ctx.inputs; `step` the upstream step (or SOURCE).

    A per-session step's input from a per-session step is the same session's instance
    (`sessions="same"`). A per-fold or global step reads many sessions: "all", or for a fold its
    "train" or "test" sessions; the function then gets {session id: path}. A per-session step
    reads a per-fold step's results about it with `sessions="fold"`: the instance of the fold
    whose test sessions include this one (a session in no fold, when nothing trains a model, then
    gets no instance of the step). An `optional` input without an instance (its step does not apply to
    the session) is left out of ctx.inputs instead, and the step runs without it.
    """

    name: str
    step: str
    sessions: Selection = "same"
    optional: bool = False


@dataclass(frozen=True)
class SessionRef:
    """A session as discovered from the workspace's sources, before anything ran.

    `kind` is the source kind (cad120, mcap, rosbag, simulated). `root` is the folder the
    source files are named relative to (so moving a dataset keeps its keys), `files` the source
    files whose bytes the session's first step reads (empty when `producer` makes them), and
    `locator` whatever that step needs to find the session again (a VideoRef, a path, a
    simulation address). Subject and activity may be "" when the source does not say.
    `evaluation_only` marks a session that is never training data (a robot log): it is tested
    in a fold of its own subject, by the model trained on every training session.
    """

    session_id: str
    kind: str
    subject: str = ""
    activity: str = ""
    root: Path | None = None
    files: tuple[Path, ...] = ()
    producer: str | None = None
    locator: Any = None
    evaluation_only: bool = False


@dataclass(frozen=True)
class Fold:
    """Leave-one-subject-out: `name` is the fold target, the held-out subject's sessions test.
    An evaluation-only subject's fold trains on every training session."""

    name: str
    test_subject: str
    train: tuple[str, ...]
    test: tuple[str, ...]

    @property
    def number(self) -> str:
        """The metrics' and predictions' fold value: the held-out subject's number ('Subject3' -> '3')."""
        return self.test_subject.removeprefix("Subject")


@dataclass
class StepContext:
    """What a step function gets. `inputs` maps each Input.name to a Path (an upstream entry's
    folder, or for SOURCE the session's root) or, for many sessions, {session id: Path}."""

    step: str
    target: str
    params: dict[str, Any]
    inputs: dict[str, Any]
    out_dir: Path
    session: SessionRef | None = None
    fold: Fold | None = None
    cpus: int = 1  # this task's share of the cores (e.g. an OR-Tools solver's num_workers)

    def output(self, name: str) -> Path:
        path = self.out_dir / name
        path.parent.mkdir(parents=True, exist_ok=True)
        return path


@dataclass(frozen=True)
class Ready:
    """One instance of a checked step, its inputs committed: what the step's `check` sees.

    `facts` maps each input name to the facts its upstream entry recorded (the dict the upstream
    step function returned), or for a many-session input to {session id: facts}; source files
    have none."""

    target: str
    session: SessionRef | None
    facts: dict[str, Any]


class NotRunnable(MissingInputError):
    """Raised by a step's check: the instances `targets` lack what the step needs, said once."""

    def __init__(self, message: str, targets: Iterable[str]):
        super().__init__(message)
        self.targets = frozenset(targets)


@dataclass(frozen=True)
class Step:
    name: str
    version: int
    expand: Expansion
    func: Callable[[StepContext], dict[str, Any] | None]
    params: Mapping[str, Any] = field(default_factory=dict)
    inputs: tuple[Input, ...] = ()
    outputs: tuple[str, ...] = ()
    # Per-session steps: only sessions whose source kind is listed (None: every session).
    source_kinds: frozenset[str] | None = None
    # Results to publish into the workspace: output name -> path template under results/,
    # formatted with session_id, subject, activity, target.
    publish: Mapping[str, str] = field(default_factory=dict)
    # Modules whose source this step's output depends on (its own and the stages it calls). The
    # version decides the key; a source change under an unchanged version only makes status warn.
    code: tuple[str, ...] = ()
    # A precondition over all the step's instances at once, from what their inputs recorded: the
    # runner holds the instances until every one has its inputs, then calls check(ready) once;
    # NotRunnable fails the instances it names with its one message (any other AtcrfError fails
    # them all), and the others run. Checking all at once gives one message, not one per session.
    check: Callable[[Sequence[Ready]], None] | None = None
    doc: str = ""

    def applies_to(self, session: SessionRef) -> bool:
        return self.source_kinds is None or session.kind in self.source_kinds

    def resolve_params(self, configured: Mapping[str, Any]) -> dict[str, Any]:
        """Defaults overridden by the workspace's [steps.<name>] table; unknown names are errors."""
        unknown = sorted(set(configured) - set(self.params))
        if unknown:
            from stages.errors import UsageError

            raise UsageError(
                f"atcrf.toml [steps.{self.name}]: unknown parameter {', '.join(unknown)} "
                f"(expected one of {', '.join(sorted(self.params)) or 'none'})"
            )
        import json

        # as JSON sees them (tuples become lists), so that fresh and stored parameters compare equal
        return json.loads(json.dumps({**self.params, **configured}, sort_keys=True))
