"""A full disk, for real: a workspace on a small tmpfs. The step that fills it fails with the path
and the space it needed, nothing partial is left in the cache, results/, the catalog or the
ledger, and the run after the disk is enlarged resumes where the full one stopped."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
from pathlib import Path

import duckdb
import pytest
from workspaces import atcrf

from pipeline import workflow, workspace
from stages.disk import NoSpaceError

# simulated sessions of about 2.4 MB of cache each up to frames, 2 MB up to convert (the catalog about 0.4 MB)
ONE_ACTIVITY = ["--subjects", "1", "--activities", "making_cereal", "--no-depth", "--videos-per-activity"]


@pytest.fixture
def tmpfs(tmp_path):
    """mount(size) -> a fresh tmpfs of that size (e.g. "3m"); each is unmounted afterwards."""
    mounted: list[Path] = []

    def mount(size: str) -> Path:
        if os.geteuid() != 0:
            pytest.skip("mounting a tmpfs needs root; the full-disk test runs on a real small filesystem only")
        point = tmp_path / f"disk{len(mounted)}"
        point.mkdir()
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(point)], capture_output=True)
        if done.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
        mounted.append(point)
        return point

    yield mount
    for point in mounted:
        if subprocess.run(["umount", str(point)]).returncode != 0:
            subprocess.run(["umount", "-l", str(point)], check=True)


def resize(point: Path, size: str) -> None:
    subprocess.run(["mount", "-o", f"remount,size={size}", str(point)], check=True)


def leftovers(ws: Path) -> list[str]:
    """Temporaries and half-written files anywhere in the workspace."""
    found = [p for p in ws.rglob("*") if ".tmp" in p.name or p.name.startswith(".trash-")]
    found += list((ws / ".atcrf" / "tmp").iterdir())
    return sorted(str(p.relative_to(ws)) for p in found)


def check_entries(cache: Path) -> list[Path]:
    """Every committed entry holds exactly the outputs its manifest lists, with their digests."""
    entries = [p.parent for p in cache.glob("*/*/manifest.json")]
    for entry in entries:
        outputs = json.loads((entry / "manifest.json").read_text())["outputs"]
        files = {p.relative_to(entry).as_posix(): p for p in entry.rglob("*") if p.is_file()}
        assert set(files) == {*outputs, "manifest.json"}, entry
        for name, want in outputs.items():
            data = files[name].read_bytes()
            assert (len(data), hashlib.sha256(data).hexdigest()) == (want["size"], want["sha256"]), files[name]
    return entries


def results(ws: Path) -> dict[str, bytes]:
    root = ws / "results"
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def fill(folder: Path) -> Path:
    """Write a file until the filesystem has no room left; returns it."""
    filler = folder / "filler"
    with open(filler, "wb", buffering=0) as f:
        block = b"\0" * 65536
        try:
            while True:
                f.write(block)
        except OSError:
            pass
    with open(filler, "ab", buffering=0) as f:  # the last partial block
        try:
            while True:
                f.write(b"\0" * 512)
        except OSError:
            pass
    return filler


def test_a_step_that_fills_the_disk_fails_cleanly_and_the_next_run_resumes(tmp_path, tmpfs, capsys):
    reference = tmp_path / "reference"
    assert atcrf(capsys, "init", "--workspace", reference, "--simulate", *ONE_ACTIVITY, "3")[0] == 0
    assert atcrf(capsys, "run", "--workspace", reference, "--until", "convert", "--quiet")[0] == 0

    disk = tmpfs("3m")  # room for one session's steps, not three
    ws = disk / "ws"
    assert atcrf(capsys, "init", "--workspace", ws, "--simulate", *ONE_ACTIVITY, "3")[0] == 0
    code, out, err = atcrf(capsys, "run", "--workspace", ws, "--until", "convert", "--quiet")
    assert code == 1
    failed = [line for line in err.splitlines() if line.startswith("failed:")]
    assert len(failed) == 1, err  # the step that filled the disk: nothing was started after it
    assert f"no space left on device writing {ws / '.atcrf' / 'cache'}/" in failed[0]
    assert "it needs more than " in failed[0] and f"free on {disk}" in failed[0]
    assert "Free some space and run again" in failed[0]

    assert leftovers(ws) == []
    entries = check_entries(ws / ".atcrf" / "cache")
    ran = len(entries)
    assert 0 < ran < 4
    if out:  # the catalog had room after the failed step's outputs were discarded
        assert out.strip() == f"6 steps: {ran} ran, 0 cached, {6 - ran} failed"
        with duckdb.connect(str(ws / "catalog.duckdb"), read_only=True) as con:
            assert con.execute("select count(*) from steps where status = 'failed'").fetchone() == (6 - ran,)
    else:  # it had not: said after the step's failure, and no catalog rather than a partial one
        lines = err.splitlines()
        assert len(lines) == 2 and lines[1].startswith(
            f"atcrf: no space left on device writing {ws / 'catalog.duckdb'}: "
        )
        assert not (ws / "catalog.duckdb").exists()
    outputs = [p for e in entries for p in e.iterdir()]
    for published in (ws / "results").rglob("*"):
        if published.is_file():  # a link to a committed output, never a copy cut short
            assert any(os.path.samefile(published, p) for p in outputs), published

    resize(disk, "64m")
    code, out, err = atcrf(capsys, "run", "--workspace", ws, "--until", "convert", "--quiet")
    assert (code, out.strip()) == (0, f"6 steps: {6 - ran} ran, {ran} cached, 0 failed"), err
    assert leftovers(ws) == []
    assert results(ws) == results(reference)


def test_a_full_disk_at_the_catalog_or_the_ledger_keeps_what_was_there(tmpfs, capsys):
    disk = tmpfs("16m")
    ws = disk / "ws"
    assert atcrf(capsys, "init", "--workspace", ws, "--simulate", *ONE_ACTIVITY, "1")[0] == 0
    assert atcrf(capsys, "run", "--workspace", ws, "--until", "convert", "--quiet")[0] == 0
    catalog = (ws / "catalog.duckdb").read_bytes()
    filler = fill(disk)

    with pytest.raises(NoSpaceError) as caught:
        workflow.refresh(workspace.load(ws))
    assert str(caught.value).startswith(f"no space left on device writing {ws / 'catalog.duckdb'}: it needs more than ")
    assert (ws / "catalog.duckdb").read_bytes() == catalog
    assert leftovers(ws) == []

    runs = sorted((ws / ".atcrf" / "runs").iterdir())
    code, _, err = atcrf(capsys, "run", "--workspace", ws, "--until", "convert", "--quiet")
    assert code == 1
    assert err.startswith(f"atcrf: no space left on device writing {ws / '.atcrf' / 'runs'}/"), err
    assert "run.json: it needs " in err and len(err.splitlines()) == 1
    assert sorted((ws / ".atcrf" / "runs").iterdir()) == runs  # no run folder without its run.json
    assert leftovers(ws) == []

    filler.unlink()
    code, out, err = atcrf(capsys, "run", "--workspace", ws, "--until", "convert", "--quiet")
    assert (code, out.strip()) == (0, "2 steps: 0 ran, 2 cached, 0 failed"), err
    with duckdb.connect(str(ws / "catalog.duckdb"), read_only=True) as con:
        assert con.execute("select count(*) from runs").fetchone() == (2,)
