"""The run ledger: every run and every step instance it settled.

`.atcrf/runs/<run id>/` per run, created with an exclusive mkdir: the first free number above
the highest existing one, so ids increase and two runs started at once never share one. Only the
run's own scheduler process writes its folder: `run.json` (replaced atomically at start and at
the end) and `steps.jsonl` (one line appended per settled instance, flushed at once, so a killed
run keeps every line it wrote). A run still marked running whose process is gone reads back as
interrupted. A full disk fails the write with a NoSpaceError and leaves no partial file or line.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pipeline.engine.store import pid_alive
from stages.disk import NoSpaceError, writing

RUN_FILE = "run.json"
STEPS_FILE = "steps.jsonl"


def utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


def write_json_atomic(path: Path, value: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    text = json.dumps(value, sort_keys=True)
    with writing(path, needed=len(text.encode()), partial=tmp):
        tmp.write_text(text)
    os.replace(tmp, path)


@dataclass
class RunRecord:
    run_id: int
    folder: Path
    info: dict[str, Any]

    def record(self, step: str, target: str, key: str | None, status: str, seconds: float, error: str | None) -> None:
        line = json.dumps(
            {
                "run_id": self.run_id,
                "step": step,
                "target": target,
                "key": key,
                "status": status,
                "seconds": round(seconds, 6),
                "error": error,
                "finished_at": utc_now(),
            },
            sort_keys=True,
        )
        path = self.folder / STEPS_FILE
        data = (line + "\n").encode()
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            end = os.lseek(fd, 0, os.SEEK_END)
            with writing(path, needed=len(data)):
                try:
                    while data:
                        data = data[os.write(fd, data) :]
                except OSError:
                    os.ftruncate(fd, end)  # no cut-short line for the next one to be appended to
                    raise
        finally:
            os.close(fd)

    def finish(self, status: str, summary: dict[str, Any]) -> None:
        self.info.update(summary, status=status, finished_at=utc_now())
        write_json_atomic(self.folder / RUN_FILE, self.info)


class Ledger:
    def __init__(self, runs_dir: Path):
        self.dir = Path(runs_dir)

    def run_ids(self) -> list[int]:
        if not self.dir.is_dir():
            return []
        return sorted(int(p.name) for p in self.dir.iterdir() if p.name.isdigit())

    def start(self, command: str, executor: str, jobs: int, atcrf_version: str) -> RunRecord:
        self.dir.mkdir(parents=True, exist_ok=True)
        run_id = (self.run_ids() or [0])[-1] + 1
        while True:
            folder = self.dir / f"{run_id:06d}"
            try:
                folder.mkdir()
                break
            except FileExistsError:
                run_id += 1
        info = {
            "run_id": run_id,
            "started_at": utc_now(),
            "finished_at": None,
            "status": "running",
            "command": command,
            "executor": executor,
            "jobs": jobs,
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "atcrf_version": atcrf_version,
        }
        try:
            with writing(folder / STEPS_FILE, needed=0):
                (folder / STEPS_FILE).touch()
            write_json_atomic(folder / RUN_FILE, info)
        except NoSpaceError:
            shutil.rmtree(folder, ignore_errors=True)  # no run folder without its run.json
            raise
        return RunRecord(run_id, folder, info)

    def runs(self) -> list[dict[str, Any]]:
        out = []
        host = socket.gethostname()
        for run_id in self.run_ids():
            path = self.dir / f"{run_id:06d}" / RUN_FILE
            try:
                info = json.loads(path.read_text())
            except (OSError, ValueError):
                continue  # the folder was just created; its run.json follows
            if info["status"] == "running" and info["host"] == host and not pid_alive(info["pid"]):
                info["status"] = "interrupted"
            out.append(info)
        return out

    def step_files(self) -> list[Path]:
        return [p for p in (self.dir / f"{run_id:06d}" / STEPS_FILE for run_id in self.run_ids()) if p.is_file()]

    def steps(self) -> list[dict[str, Any]]:
        out = []
        for run_id in self.run_ids():
            path = self.dir / f"{run_id:06d}" / STEPS_FILE
            try:
                lines = path.read_text().splitlines()
            except OSError:
                continue
            for line in lines:
                try:
                    out.append(json.loads(line))
                except ValueError:
                    continue  # the last line of a killed run may be cut short
        return out
