"""The results tree: the current outputs under stable names (`results/...`).

Cache entries are named by key, which changes with every parameter; results/ names the current
ones by what they are (e.g. results/frames/subject=Subject1/<session>.parquet), as declared by
each step's `publish` templates. Files are hard links into the store (a copy across
filesystems), each replaced atomically (a copy the disk has no room for is removed and named
with the space it needs); after a run over the whole workspace, files no current
entry publishes are removed. The catalog's views read this tree.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from pipeline.engine.graph import Graph, InstanceId
from pipeline.engine.store import Entry, pid_alive
from stages.disk import NO_SPACE_ERRNOS, writing

UNKNOWN = "unknown"


def link_or_copy(src: Path, dest: Path) -> None:
    try:
        os.link(src, dest)
    except FileNotFoundError:
        raise
    except OSError as exc:  # another filesystem, or links not supported (a full disk fails a copy too)
        if exc.errno in NO_SPACE_ERRNOS:
            raise
        shutil.copyfile(src, dest)


def place(src: Path, dest: Path, attempts: int = 3) -> None:
    """Put `src` at `dest` atomically (a concurrent run's prune may remove an empty folder under
    us: then the folder is made again and the placing retried)."""
    if dest.exists() and os.path.samefile(src, dest):
        return
    tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
    for attempt in range(attempts):
        dest.parent.mkdir(parents=True, exist_ok=True)
        try:
            with writing(dest, needed=src.stat().st_size, partial=tmp):
                link_or_copy(src, tmp)
            os.replace(tmp, dest)
            break
        except FileNotFoundError:
            if attempt == attempts - 1:
                raise
    # rename() does nothing when both names are links to one file (another run placed it meanwhile)
    tmp.unlink(missing_ok=True)


def abandoned(path: Path) -> bool:
    """A `.<name>.<pid>.tmp` file of a process that died before renaming it into place."""
    parts = path.name.split(".")
    return path.name.endswith(".tmp") and len(parts) > 3 and parts[-2].isdigit() and not pid_alive(int(parts[-2]))


def publish(results: Path, graph: Graph, entries: dict[InstanceId, Entry], prune: bool) -> list[Path]:
    written: list[Path] = []
    tops = {
        results / template.split("/")[0] for inst in graph.instances.values() for template in inst.step.publish.values()
    }
    for iid, inst in graph.instances.items():
        entry = entries.get(iid)
        if not inst.step.publish or entry is None:
            continue
        fields = {"target": inst.target, "session_id": inst.target, "subject": UNKNOWN, "activity": UNKNOWN}
        if inst.session is not None:
            fields.update(
                {k: v for k, v in (("subject", inst.session.subject), ("activity", inst.session.activity)) if v}
            )
        fields.update({k: v for k, v in entry.manifest.get("facts", {}).items() if v})
        for output, template in inst.step.publish.items():
            dest = results / template.format(**fields)
            place(entry.path / output, dest)
            written.append(dest)
    if prune:
        keep = set(written)
        for top in tops:
            for path in sorted(top.rglob("*"), reverse=True):
                if path.name.startswith(".") and not abandoned(path):
                    continue  # another run's file on its way into place
                try:
                    if path.is_file() and (path not in keep or path.name.startswith(".")):
                        path.unlink(missing_ok=True)
                    elif path.is_dir() and not any(path.iterdir()):
                        path.rmdir()
                except OSError:
                    pass  # a concurrent run is placing files here; it prunes after itself
    return written
