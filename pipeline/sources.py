"""A workspace's sources (atcrf.toml `[[source]]` tables, `init --source`, `init --simulate`) and
the sessions discovered from them, before anything runs.

Discovery also validates: a source that holds no recording of its kind (a CAD-120 root without
videos; a bag, MCAP or folder of them of which none opens with messages) is a configuration error
(UsageError, exit 2) at init, status and run, not a failed step later. One bad recording among good
ones is not: its convert step fails, and the others run. Sessions are: a CAD-120 video's id, a
bag's or MCAP's file stem, or the simulator's video id.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from pipeline.engine.step import SessionRef
from stages.errors import InputError, UsageError
from stages.ingest.simulate.config import SimulationConfig

SOURCE_KINDS = ("cad120", "rosbag", "mcap", "simulated")
# Which simulated videos exist, not what a video looks like: kept out of each video's key.
CORPUS_FIELDS = ("subjects", "activities", "videos_per_activity")
SHOWN_IN_TOML = (*CORPUS_FIELDS, "seed", "depth")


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

    def label(self) -> str:
        return self.kind if self.path is None else f"{self.kind}:{self.path}"


def parse_source(text: str, base: Path) -> SourceSpec:
    """`cad120:PATH`, `rosbag:PATH` or `mcap:PATH` (relative paths against base)."""
    kind, sep, path = text.partition(":")
    if not sep or kind not in ("cad120", "rosbag", "mcap") or not path:
        raise UsageError(f"--source {text}: expected cad120:PATH, rosbag:PATH or mcap:PATH")
    resolved = (base / path).resolve()
    if not resolved.exists():
        raise UsageError(f"--source {text}: {resolved} does not exist")
    return SourceSpec(kind, resolved)


def simulation_defaults() -> dict[str, Any]:
    config = SimulationConfig()
    return {f.name: getattr(config, f.name) for f in fields(SimulationConfig)}


def simulation_config(params: dict[str, Any]) -> SimulationConfig:
    unknown = sorted(set(params) - set(simulation_defaults()))
    if unknown:
        raise UsageError(
            f"simulated source: unknown parameter {', '.join(unknown)} "
            f"(expected some of {', '.join(simulation_defaults())})"
        )
    try:
        return SimulationConfig(**params)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"simulated source: {exc}") from None


def simulation_source(chosen: dict[str, Any]) -> SourceSpec:
    """The [[source]] table of a simulated corpus: its main parameters spelled out."""
    params = {name: simulation_defaults()[name] for name in SHOWN_IN_TOML} | chosen
    simulation_config(params)  # refuse bad values now rather than at the first run
    return SourceSpec("simulated", None, {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()})


def simulate_step_params(params: dict[str, Any]) -> dict[str, Any]:
    """The simulate step's parameters: the simulated source's, less those choosing the videos."""
    return {k: v for k, v in params.items() if k not in CORPUS_FIELDS}


def discover_sessions(sources: list[SourceSpec]) -> list[SessionRef]:
    """Every session of every source, in source order; a source without sessions and duplicate
    ids are configuration errors."""
    found: list[SessionRef] = []
    for source in sources:
        refs = DISCOVER[source.kind](source)
        if not refs:
            raise UsageError(f"source {source.label()}: no {EXPECTED[source.kind]} found")
        if source.kind in ("mcap", "rosbag"):
            check_readable(source, [ref.locator for ref in refs])
        found.extend(refs)
    seen: dict[str, SessionRef] = {}
    for s in found:
        if s.session_id in seen:
            raise UsageError(
                f"session id {s.session_id} appears in two sources ({seen[s.session_id].kind} and {s.kind})"
            )
        seen[s.session_id] = s
    return found


def discover_cad120(source: SourceSpec) -> list[SessionRef]:
    from stages.ingest.cad120 import find_videos, source_files

    try:
        refs = find_videos(source.path)
    except InputError as exc:
        raise UsageError(f"source {source.label()}: {exc}") from None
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
            raise UsageError(f"source {source.label()}: {exc}") from None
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


def check_readable(source: SourceSpec, logs: list[Path]) -> None:
    """At least one of a source's logs must open and hold messages (the first that does ends the
    check, so a large folder costs one open)."""
    from stages.ingest.rosbag import message_count as bag_messages
    from stages.session_mcap import message_count as mcap_messages

    count = mcap_messages if source.kind == "mcap" else bag_messages
    problems = []
    for log in logs:
        try:
            if count(log) > 0:
                return
            problems.append(f"{log} has no messages")
        except InputError as exc:
            problems.append(str(exc))
    if len(problems) == 1:
        raise UsageError(f"source {source.label()}: {problems[0]} (expected a recording)")
    raise UsageError(
        f"source {source.label()}: none of its {len(problems)} logs opens with messages ({'; '.join(problems[:3])})"
    )


def discover_simulated(source: SourceSpec) -> list[SessionRef]:
    from stages.ingest.simulate.video import video_id_for

    cfg = simulation_config(source.params)
    return [
        SessionRef(
            session_id=video_id_for(cfg.seed, subject, activity, index),
            kind="simulated",
            subject=f"Subject{subject}",
            activity=activity,
            producer="simulate",
            locator=(subject, activity, index),
        )
        for subject in cfg.subjects
        for activity in cfg.activities
        for index in range(cfg.videos_per_activity)
    ]


DISCOVER = {
    "cad120": discover_cad120,
    "mcap": discover_mcap,
    "rosbag": discover_rosbag,
    "simulated": discover_simulated,
}
EXPECTED = {
    "cad120": "CAD-120 video",
    "mcap": "session MCAP (*.mcap)",
    "rosbag": "robot log (.bag, .mcap, .db3 or a ROS 2 bag folder)",
    "simulated": "simulated video (subjects, activities or videos_per_activity is empty)",
}
