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

Sessions are discovered from the sources on every command: a CAD-120 video's id, a bag's or
MCAP's file stem, or the simulator's video id.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.engine.step import SessionRef
from stages.errors import UsageError

CONFIG_FILE = "atcrf.toml"
STATE_DIR = ".atcrf"
SOURCE_KINDS = ("cad120", "rosbag", "mcap", "simulated")
FOLD_SCHEMES = ("leave-one-subject-out",)


@dataclass
class SourceSpec:
    kind: str
    path: Path | None = None
    params: dict[str, Any] = field(default_factory=dict)  # simulated: the simulator's parameters

    def as_toml(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind}
        if self.path is not None:
            out["path"] = str(self.path)
        out.update(self.params)
        return out


def parse_source(text: str, base: Path) -> SourceSpec:
    """`cad120:PATH`, `rosbag:PATH` or `mcap:PATH` (relative paths against base)."""
    kind, sep, path = text.partition(":")
    if not sep or kind not in ("cad120", "rosbag", "mcap") or not path:
        raise UsageError(f"--source {text}: expected cad120:PATH, rosbag:PATH or mcap:PATH")
    resolved = (base / path).resolve()
    if not resolved.exists():
        raise UsageError(f"--source {text}: {resolved} does not exist")
    return SourceSpec(kind, resolved)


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
            from pipeline.steps.simulate import step_params_of_source

            params["simulate"] = step_params_of_source(self.simulated.params)
        return params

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
        raise UsageError(f"{root} is not a workspace: no {CONFIG_FILE} (create one with `atcrf init --workspace {root}`)")
    try:
        doc = tomllib.loads(path.read_text())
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
    scheme = doc.get("folds", {}).get("scheme", FOLD_SCHEMES[0])
    if scheme not in FOLD_SCHEMES:
        raise UsageError(f"{path}: [folds] scheme {scheme!r} (expected {', '.join(FOLD_SCHEMES)})")
    return Workspace(root, sources, steps, scheme)


def default_step_params() -> dict[str, dict[str, Any]]:
    """Each step's parameters at their defaults, spelled out in a new atcrf.toml to edit."""
    from pipeline.steps import PIPELINE, simulate

    return {s.name: dict(s.params) for s in PIPELINE if s.params and s is not simulate.STEP}  # simulate's: the source's


def init(root: Path, sources: list[SourceSpec]) -> Workspace:
    root = Path(root).resolve()
    if (root / CONFIG_FILE).exists():
        raise UsageError(f"{root / CONFIG_FILE} exists already (edit it, or choose another folder)")
    if not sources:
        raise UsageError("a workspace needs at least one --source or --simulate")
    root.mkdir(parents=True, exist_ok=True)
    ws = Workspace(root, sources, default_step_params())
    ws.save()
    return ws


def discover_sessions(ws: Workspace) -> list[SessionRef]:
    """Every session of every source, in source order; duplicate ids are a configuration error."""
    found: list[SessionRef] = []
    for source in ws.sources:
        found.extend(DISCOVER[source.kind](source))
    seen: dict[str, SessionRef] = {}
    for s in found:
        if s.session_id in seen:
            raise UsageError(
                f"session id {s.session_id} appears in two sources ({seen[s.session_id].kind} and {s.kind})"
            )
        seen[s.session_id] = s
    return found


def discover_cad120(source: SourceSpec) -> list[SessionRef]:
    from stages.errors import InputError
    from stages.ingest.cad120 import find_videos, source_files

    try:
        refs = find_videos(source.path)
    except InputError as exc:
        raise UsageError(f"source cad120:{source.path}: {exc}") from None
    return [
        SessionRef(
            session_id=ref.video_id,
            kind="cad120",
            subject=ref.subject_name,
            activity=ref.activity_folder,
            root=source.path,
            files=tuple(source_files(ref)),
            locator=ref,
        )
        for ref in refs
    ]


def files_of(source: SourceSpec, pattern: str) -> list[Path]:
    path = source.path
    return [path] if path.is_file() else sorted(path.rglob(pattern))


def discover_mcap(source: SourceSpec) -> list[SessionRef]:
    return [
        SessionRef(session_id=p.stem, kind="mcap", root=p.parent, files=(p,), locator=p)
        for p in files_of(source, "*.mcap")
    ]


def discover_rosbag(source: SourceSpec) -> list[SessionRef]:
    """A robot log (.bag, .mcap, .db3 or a ROS 2 bag folder), or a folder of them. Robot logs are
    evaluation-only sessions of the profile's subject ("robot"): the model of every training
    subject labels them, in a fold of their own (pipeline.engine.graph.leave_one_subject_out)."""
    from stages.errors import InputError
    from stages.ingest.rosbag import BAG_SUFFIXES, bag_files
    from stages.ingest.rosbag_profile import SessionSection

    path = source.path
    if path.is_file() or (path / "metadata.yaml").is_file():
        logs = [path]
    else:
        folders = sorted(p.parent for p in path.rglob("metadata.yaml"))
        logs = folders + sorted(
            p for p in path.rglob("*") if p.suffix in BAG_SUFFIXES and not any(f in p.parents for f in folders)
        )
    refs = []
    for log in logs:
        try:
            files = tuple(bag_files(log))
        except InputError as exc:
            raise UsageError(f"source rosbag:{source.path}: {exc}") from None
        refs.append(
            SessionRef(
                session_id=log.stem if log.is_file() else log.name,
                kind="rosbag",
                subject=SessionSection().subject,
                root=log.parent,
                files=files,
                locator=log,
                evaluation_only=True,
            )
        )
    return refs


def discover_simulated(source: SourceSpec) -> list[SessionRef]:
    from pipeline.steps.simulate import simulated_sessions

    return simulated_sessions(source.params)


DISCOVER = {
    "cad120": discover_cad120,
    "mcap": discover_mcap,
    "rosbag": discover_rosbag,
    "simulated": discover_simulated,
}
