"""Content digests of files, each file hashed once.

A file's sha256 is remembered under its path with (size, mtime_ns, inode): while those agree the
bytes are taken as unchanged and not read again, so a no-op re-run over a large corpus costs one
stat per file. Touching a file (new mtime, same bytes) costs one re-read and changes no key.
The memory is one JSON file per workspace, replaced atomically; concurrent runs may each drop
the other's additions, which only costs a re-hash later.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from stages.disk import writing

CHUNK = 1 << 20


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(CHUNK), b""):
            h.update(block)
    return h.hexdigest()


def combine(named_digests: Mapping[str, str]) -> str:
    """One digest over {name: digest}, independent of the mapping's order."""
    h = hashlib.sha256()
    for name in sorted(named_digests):
        h.update(name.encode())
        h.update(b"\0")
        h.update(named_digests[name].encode())
        h.update(b"\n")
    return h.hexdigest()


def tree_files(root: Path) -> list[Path]:
    """Every regular file below root, sorted by relative path."""
    return sorted((p for p in root.rglob("*") if p.is_file()), key=lambda p: p.relative_to(root).as_posix())


class DigestCache:
    def __init__(self, path: Path | None):
        self.path = path
        self.known: dict[str, list] = {}
        self.dirty = False
        if path is not None and path.is_file():
            try:
                self.known = json.loads(path.read_text())
            except (OSError, ValueError):
                self.known = {}  # a damaged memory only costs re-hashing

    def file(self, path: Path) -> str:
        st = os.stat(path)
        stamp = [st.st_size, st.st_mtime_ns, st.st_ino]
        key = str(path)
        hit = self.known.get(key)
        if hit is not None and hit[:3] == stamp:
            return hit[3]
        digest = sha256_file(path)
        self.known[key] = [*stamp, digest]
        self.dirty = True
        return digest

    def files(self, root: Path, paths: Iterable[Path]) -> str:
        """One digest over files named relative to root (moving the whole root keeps it)."""
        return combine({Path(p).relative_to(root).as_posix(): self.file(Path(p)) for p in paths})

    def save(self) -> None:
        if self.path is None or not self.dirty:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        text = json.dumps(self.known, separators=(",", ":"))
        with writing(self.path, needed=len(text.encode()), partial=tmp):
            tmp.write_text(text)
        os.replace(tmp, self.path)
        self.dirty = False
