"""The content-addressed store: `.atcrf/cache/<step>/<key>/` = outputs + manifest.json.

Committing an entry: the step writes into a temporary folder beside the entries (same
filesystem), the output digests are computed, manifest.json is written last, and the folder is
renamed to its key. Rename is atomic, so an entry either exists complete or not at all; a folder
without a manifest is never read. If another process committed the same key first, the loser
discards its copy (same key, same bytes). No lock is ever taken. Temporaries of processes that
died (or older than a day) are swept at the start of a run.

The manifest is also the provenance record: key ingredients, output digests, run id, timing.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.engine.digests import combine, sha256_file, tree_files

MANIFEST = "manifest.json"
TEMP_PREFIX = ".tmp-"
TRASH_PREFIX = ".trash-"
STALE_AFTER_S = 24 * 3600


@dataclass(frozen=True)
class Entry:
    step: str
    key: str
    path: Path
    manifest: dict[str, Any]

    @property
    def outputs_digest(self) -> str:
        return self.manifest["outputs_digest"]


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class Store:
    def __init__(self, root: Path):
        self.root = Path(root)

    def entry_path(self, step: str, key: str) -> Path:
        return self.root / step / key

    def lookup(self, step: str, key: str) -> Entry | None:
        path = self.entry_path(step, key)
        try:
            manifest = json.loads((path / MANIFEST).read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return None  # unreadable manifest: treated as absent, the step reruns
        return Entry(step, key, path, manifest)

    def new_temp(self, step: str, key: str) -> Path:
        parent = self.root / step
        parent.mkdir(parents=True, exist_ok=True)
        prefix = f"{TEMP_PREFIX}{socket.gethostname()}-{os.getpid()}-{key[:12]}-"
        return Path(tempfile.mkdtemp(prefix=prefix, dir=parent))

    def commit(self, temp: Path, step: str, key: str, manifest: dict[str, Any]) -> Entry:
        """Digest the outputs in `temp`, write the manifest last, rename into place."""
        outputs: dict[str, dict[str, Any]] = {
            p.relative_to(temp).as_posix(): {"sha256": sha256_file(p), "size": p.stat().st_size}
            for p in tree_files(temp)
        }
        manifest = {
            **manifest,
            "key": key,
            "outputs": outputs,
            "outputs_digest": combine({k: v["sha256"] for k, v in outputs.items()}),
        }
        with open(temp / MANIFEST, "w") as f:
            json.dump(manifest, f, indent=1, sort_keys=True)
            f.flush()
            os.fsync(f.fileno())
        final = self.entry_path(step, key)
        if final.is_dir() and not (final / MANIFEST).is_file():
            self.remove(Entry(step, key, final, {}))  # damaged from outside: never read, replaced
        try:
            os.rename(temp, final)
        except OSError:
            if not (final / MANIFEST).is_file():
                raise
            shutil.rmtree(temp, ignore_errors=True)  # lost the race: the winner's copy is the same
            winner = self.lookup(step, key)
            assert winner is not None
            return winner
        return Entry(step, key, final, manifest)

    def discard(self, temp: Path) -> None:
        shutil.rmtree(temp, ignore_errors=True)

    def entries(self) -> Iterator[Entry]:
        if not self.root.is_dir():
            return
        for step_dir in sorted(p for p in self.root.iterdir() if p.is_dir()):
            for path in sorted(step_dir.iterdir()):
                if path.name.startswith("."):
                    continue
                entry = self.lookup(step_dir.name, path.name)
                if entry is not None:
                    yield entry

    def remove(self, entry: Entry) -> None:
        """Rename out of the way first, so no reader ever sees a half-deleted entry."""
        trash = entry.path.with_name(f"{TRASH_PREFIX}{entry.key}-{os.getpid()}")
        try:
            os.rename(entry.path, trash)
        except FileNotFoundError:
            return
        shutil.rmtree(trash, ignore_errors=True)

    def sweep(self, now: float | None = None) -> int:
        """Remove temporaries whose writer died (this host) or that are older than a day."""
        now = time.time() if now is None else now
        host = socket.gethostname()
        removed = 0
        if not self.root.is_dir():
            return 0
        for step_dir in self.root.iterdir():
            if not step_dir.is_dir():
                continue
            for path in step_dir.iterdir():
                if not path.name.startswith((TEMP_PREFIX, TRASH_PREFIX)):
                    continue
                if path.name.startswith(TRASH_PREFIX) or self.temp_is_stale(path, host, now):
                    shutil.rmtree(path, ignore_errors=True)
                    removed += 1
        return removed

    @staticmethod
    def temp_is_stale(path: Path, host: str, now: float) -> bool:
        try:
            age = now - path.stat().st_mtime
        except FileNotFoundError:
            return False
        if age > STALE_AFTER_S:
            return True
        # name: .tmp-<host>-<pid>-<key12>-<random>; the host may itself contain dashes
        parts = path.name[len(TEMP_PREFIX) :].split("-")
        try:
            pid = int(parts[-3])
        except (IndexError, ValueError):
            return True
        temp_host = "-".join(parts[:-3])
        return temp_host == host and not pid_alive(pid)
