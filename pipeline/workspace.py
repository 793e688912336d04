"""A workspace: `atcrf.toml` (what to process, with which parameters) and `.atcrf/` (the cache,
the run ledger, digests), plus `results/` (the current outputs under stable names) and
`catalog.duckdb`.

atcrf.toml:

    [[source]]                      # any number; kinds: cad120, rosbag, mcap (a path each), or
    kind = "cad120"                 # one simulated corpus with its parameters
    path = "/data/CAD-120"

    [[source]]
    kind = "simulated"
    subjects = [1, 3, 4, 5]
    activities = ["arranging_objects", ...]
    videos_per_activity = 3
    seed = 0

    [steps.convert]                 # parameters of each step (defaults when absent)
    rate_hz = 14.0

    [folds]
    scheme = "leave-one-subject-out"

Sessions are discovered from the sources (pipeline.sources) on every command; init, status and
run also check the [steps.*] parameters against the steps' declarations.
"""

from __future__ import annotations

import sys
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.engine.step import Step
from pipeline.sources import SOURCE_KINDS, SourceSpec, discover_sessions, simulate_step_params
from pipeline.steps import PIPELINE, simulate
from stages.errors import UsageError

CONFIG_FILE = "atcrf.toml"
STATE_DIR = ".atcrf"
FOLD_SCHEMES = ("leave-one-subject-out",)


@dataclass
class Workspace:
    root: Path
    sources: list[SourceSpec]
    steps: dict[str, dict[str, Any]] = field(default_factory=dict)
    fold_scheme: str = FOLD_SCHEMES[0]

    @property
    def state(self) -> Path:
        return self.root / STATE_DIR

    @property
    def cache_dir(self) -> Path:
        return self.state / "cache"

    @property
    def runs_dir(self) -> Path:
        return self.state / "runs"

    @property
    def digests_file(self) -> Path:
        return self.state / "digests.json"

    @property
    def tmp_dir(self) -> Path:
        return self.state / "tmp"

    @property
    def results_dir(self) -> Path:
        return self.root / "results"

    @property
    def catalog_path(self) -> Path:
        return self.root / "catalog.duckdb"

    @property
    def simulated(self) -> SourceSpec | None:
        return next((s for s in self.sources if s.kind == "simulated"), None)

    def step_params(self) -> dict[str, dict[str, Any]]:
        """[steps.*] tables; the simulate step's parameters are the simulated source's."""
        params = {name: dict(values) for name, values in self.steps.items()}
        if self.simulated is not None:
            params["simulate"] = simulate_step_params(self.simulated.params)
        return params

    def check_step_params(self, steps: Sequence[Step] = PIPELINE) -> None:
        """Refuse an unknown step or parameter in [steps.*], a value whose type is not its
        default's (an integer may stand for a number) or a list of names that repeats one (two
        policies of the same name), naming atcrf.toml and the key."""
        path = self.root / CONFIG_FILE
        declared = {s.name: s for s in steps}
        for name, values in self.steps.items():
            if name == simulate.STEP.name:
                raise UsageError(
                    f"{path}: [steps.{name}]: the simulate step's parameters are those of the simulated "
                    "[[source]]: set them there"
                )
            if name not in declared:
                raise UsageError(f"{path}: [steps.{name}]: unknown step (expected one of {', '.join(declared)})")
            params = declared[name].params
            for key, value in values.items():
                if key not in params:
                    raise UsageError(
                        f"{path}: [steps.{name}]: unknown parameter {key} "
                        f"(expected one of {', '.join(sorted(params)) or 'none'})"
                    )
                expected = type_mismatch(value, params[key])
                if expected is not None:
                    raise UsageError(
                        f"{path}: [steps.{name}] {key} = {shown(value)}: expected {expected} "
                        f"(default {shown(params[key])})"
                    )
                twice = repeated_name(value)
                if twice is not None:
                    raise UsageError(
                        f"{path}: [steps.{name}] {key} = {shown(value)}: {twice!r} appears twice "
                        "(expected each name once)"
                    )

    def config_text(self) -> str:
        import tomli_w

        doc: dict[str, Any] = {"source": [s.as_toml() for s in self.sources]}
        doc["steps"] = self.steps
        doc["folds"] = {"scheme": self.fold_scheme}
        header = "# atcrf workspace. Edit freely: `atcrf status --explain` shows what a change reruns.\n"
        return header + tomli_w.dumps(doc)

    def save(self) -> None:
        from stages.fileio import atomic_output

        with atomic_output(self.root / CONFIG_FILE) as tmp:
            tmp.write_text(self.config_text())
        for folder in (self.cache_dir, self.runs_dir, self.tmp_dir):
            folder.mkdir(parents=True, exist_ok=True)


def load(root: Path | str) -> Workspace:
    root = Path(root).resolve()
    path = root / CONFIG_FILE
    if not path.is_file():
        raise UsageError(
            f"{root} is not a workspace: no {CONFIG_FILE} (create one with `atcrf init --workspace {root}`)"
        )
    try:
        doc = tomllib.loads(path.read_text())
    except UnicodeDecodeError as exc:
        raise UsageError(f"{path}: byte {exc.start}: not UTF-8 text (expected a TOML file)") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{path}: {exc}") from None
    sources = []
    for i, table in enumerate(doc.get("source", [])):
        table = dict(table)
        kind = table.pop("kind", None)
        if kind not in SOURCE_KINDS:
            raise UsageError(f"{path}: source {i + 1}: kind {kind!r} (expected one of {', '.join(SOURCE_KINDS)})")
        raw_path = table.pop("path", None)
        if kind != "simulated" and raw_path is None:
            raise UsageError(f"{path}: source {i + 1} ({kind}) has no path")
        sources.append(SourceSpec(kind, (root / raw_path).resolve() if raw_path else None, table))
    if sum(s.kind == "simulated" for s in sources) > 1:
        raise UsageError(f"{path}: more than one simulated source (expected at most one)")
    steps = doc.get("steps", {})
    if not isinstance(steps, dict) or not all(isinstance(v, dict) for v in steps.values()):
        raise UsageError(f"{path}: [steps] must hold one table per step, e.g. [steps.convert]")
    steps = upgraded_steps(steps, path)
    scheme = doc.get("folds", {}).get("scheme", FOLD_SCHEMES[0])
    if scheme not in FOLD_SCHEMES:
        raise UsageError(f"{path}: [folds] scheme {scheme!r} (expected {', '.join(FOLD_SCHEMES)})")
    return Workspace(root, sources, steps, scheme)


# [steps.<step>] parameters of the previous release -> (the parameter now, its value from the old one)
RENAMED_PARAMS: dict[tuple[str, str], tuple[str, Any]] = {
    ("fit", "C"): ("C_grid", lambda value: [value]),
    ("fit", "loss"): ("losses", lambda value: [value]),
}


def upgraded_steps(steps: dict[str, Any], path: Path) -> dict[str, Any]:
    """The [steps.*] tables with the previous release's parameters read as today's, each with a
    `deprecated:` note on stderr (workspaces made by an older `atcrf init` list every default)."""
    out = {name: dict(values) for name, values in steps.items()}
    for (step, old), (new, convert) in RENAMED_PARAMS.items():
        table = out.get(step, {})
        if old in table and new not in table:
            table[new] = convert(table.pop(old))
            print(
                f"atcrf: deprecated: {path}: [steps.{step}] {old} = {shown(steps[step][old])}; "
                f"read as {new} = {shown(table[new])}",
                file=sys.stderr,
            )
    return out


def shown(value: Any) -> str:
    """A parameter's value as atcrf.toml spells it (near enough: strings quoted, booleans lower case)."""
    return str(value).lower() if isinstance(value, bool) else repr(value)


def repeated_name(value: Any) -> str | None:
    """The first name a list of names (methods, policies, affordances) repeats, or None: each
    names one output (a policy's decisions, a method's rows), so a repeat has no meaning."""
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        return None
    return next((v for i, v in enumerate(value) if v in value[:i]), None)


AUTO = "auto"  # a default meaning "chosen on the training data", which a positive number may replace


def type_mismatch(value: Any, default: Any) -> str | None:
    """What `value` should have been to stand where `default` does, or None when it may."""
    if default is None:
        return None
    if default == AUTO:
        number = isinstance(value, int | float) and not isinstance(value, bool)
        return None if value == AUTO or (number and value > 0) else f"{AUTO!r} or a positive number"
    if isinstance(default, bool):
        return None if isinstance(value, bool) else "true or false"
    if isinstance(default, int):
        return None if isinstance(value, int) and not isinstance(value, bool) else "an integer"
    if isinstance(default, float):
        return None if isinstance(value, int | float) and not isinstance(value, bool) else "a number"
    if isinstance(default, str):
        return None if isinstance(value, str) else "a string"
    if isinstance(default, list | tuple):
        if not isinstance(value, list):
            return "a list"
        wrong = [type_mismatch(v, default[0]) for v in value] if default else []
        return next((f"a list ({w} each)" for w in wrong if w is not None), None)
    if isinstance(default, dict):
        return None if isinstance(value, dict) else "a table"
    return None


def default_step_params() -> dict[str, dict[str, Any]]:
    """Each step's parameters at their defaults, spelled out in a new atcrf.toml to edit."""
    return {s.name: dict(s.params) for s in PIPELINE if s.params and s is not simulate.STEP}  # simulate's: the source's


def init(root: Path, sources: list[SourceSpec]) -> Workspace:
    root = Path(root).resolve()
    if (root / CONFIG_FILE).exists():
        raise UsageError(f"{root / CONFIG_FILE} exists already (edit it, or choose another folder)")
    if not sources:
        raise UsageError("a workspace needs at least one --source or --simulate")
    discover_sessions(sources)  # refuse a source without recordings now rather than at the first run
    root.mkdir(parents=True, exist_ok=True)
    ws = Workspace(root, sources, default_step_params())
    ws.save()
    return ws
