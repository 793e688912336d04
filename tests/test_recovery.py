"""Damaged recordings read as far as valid: each kind cut at 50% and 90% of its storage file
converts, keeps every message complete before the cut (counted here from the intact file, not
by the code under test) and says what it lost; --strict refuses; inspect reports the damage."""

from __future__ import annotations

import json
import sqlite3
from collections import Counter
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from rosbag_data import KINDS, make_log

import pipeline.cli as cli
from stages.frames import session_row
from stages.ingest.rosbag import read_rosbag
from stages.recovery import DamagedInput
from stages.salvage import salvage_log
from stages.session_mcap import read_session_mcap


def raw_messages(log: Path) -> list[bytes]:
    """Every message's bytes, in storage order, as rosbags reads the intact log."""
    from rosbags.highlevel import AnyReader

    with AnyReader([log]) as reader:
        return [raw for _, _, raw in reader.messages()]


def complete_before(data: bytes, raws: list[bytes], cut: int) -> int:
    """Messages of an uncompressed log whose bytes end before `cut` (a message record's data
    is its last field, so where its bytes end the record ends). The reader gives messages in
    time order, not storage order, so each distinct payload's occurrences are found in the file
    and its n messages take its first n of them (equal bytes are indistinguishable)."""
    count = 0
    for raw, n in Counter(raws).items():
        ends, pos = [], 0
        while len(ends) < n:
            at = data.index(raw, pos)  # every message's bytes are in an uncompressed log
            ends.append(at + len(raw))
            pos = at + max(len(raw), 1)
        count += sum(end <= cut for end in ends)
    return count


def sqlite_rows_before(db: Path, cut: int) -> int:
    """Rows of the messages table on leaf pages wholly before `cut`, in rowid order, from the
    intact file's page map (sqlite's dbstat), up to the first leaf page past the cut."""
    with sqlite3.connect(db) as con:
        page_size = con.execute("PRAGMA page_size").fetchone()[0]
        leaves = con.execute(
            "SELECT pageno, ncell FROM dbstat WHERE name = 'messages' AND pagetype = 'leaf' ORDER BY path"
        ).fetchall()
    count = 0
    for page, cells in leaves:
        if page * page_size > cut:
            break
        count += cells
    return count


def expected_kept(kind: str, storage: Path, data: bytes, cut: int, log: Path) -> int:
    if kind == "ros2-sqlite3":
        return sqlite_rows_before(storage, cut)
    return complete_before(data, raw_messages(storage if kind != "ros1" else log), cut)


def convert(capsys, monkeypatch, *args: str) -> tuple[int, str, str]:
    monkeypatch.setattr(cli, "COMMANDS", ("convert",))
    code = cli.main(["convert", "rosbag", *args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("fraction", [0.5, 0.9])
@pytest.mark.parametrize("kind", KINDS)
def test_a_cut_log_converts_what_was_complete(capsys, monkeypatch, tmp_path: Path, kind: str, fraction: float) -> None:
    log, storage = make_log(tmp_path, kind)
    data = storage.read_bytes()
    expected = expected_kept(kind, storage, data, int(len(data) * fraction), log)
    total = len(raw_messages(storage if kind == "mcap" else log))
    storage.write_bytes(data[: int(len(data) * fraction)])
    assert 0 < expected < total

    work = tmp_path / "work"
    work.mkdir()
    salvaged = salvage_log(log, work)
    assert salvaged is not None
    assert salvaged[1].messages_read == expected
    if kind.startswith("ros2"):  # metadata.yaml knows the whole: the loss is exact
        assert salvaged[1].dropped_messages == total - expected and not salvaged[1].estimated
        assert salvaged[1].lost_seconds is not None and salvaged[1].lost_seconds > 0

    code, out, err = convert(capsys, monkeypatch, str(log), "--out", str(tmp_path / "out"))
    assert code == 0, err
    assert "recovered from damage" in err and f"read {expected} messages" in err
    session = read_session_mcap(tmp_path / "out" / f"{log.stem}.mcap")
    assert session.info.recovered and 0 < session.n_frames < 60
    row = session_row(session).to_pylist()[0]
    assert row["recovered"] is True and row["dropped_messages"] == session.info.dropped_messages

    code, out, err = convert(capsys, monkeypatch, str(log), "--out", str(tmp_path / "strict"), "--strict")
    assert code == 1 and "Traceback" not in err
    (line,) = err.strip().splitlines()
    assert line.startswith(f"{log}: damaged: ") and "--strict" in line
    assert not (tmp_path / "strict" / f"{log.stem}.mcap").exists()


@pytest.mark.parametrize("kind", KINDS)
def test_an_intact_log_is_not_recovered(tmp_path: Path, kind: str) -> None:
    log, _ = make_log(tmp_path, kind)
    assert salvage_log(log, tmp_path) is None


def session_mcap(capsys, monkeypatch, tmp_path: Path) -> tuple[Path, int]:
    """A session MCAP converted from a simulated log, and where its (one) chunk ends."""
    from mcap.reader import make_reader

    log, _ = make_log(tmp_path, "ros1")
    assert convert(capsys, monkeypatch, str(log), "--out", str(tmp_path / "out"))[0] == 0
    path = tmp_path / "out" / "robot.mcap"
    with open(path, "rb") as stream:
        (chunk,) = make_reader(stream).get_summary().chunk_indexes
    return path, chunk.chunk_start_offset + chunk.chunk_length


def test_a_session_mcap_without_summary_reads_every_frame(capsys, monkeypatch, tmp_path: Path) -> None:
    path, chunk_end = session_mcap(capsys, monkeypatch, tmp_path)
    whole = read_session_mcap(path)
    assert not whole.info.recovered
    path.write_bytes(path.read_bytes()[: chunk_end + 5])  # the recorder died writing what follows the chunk
    cut = read_session_mcap(path)
    assert cut.info.recovered and cut.n_frames == whole.n_frames
    assert (cut.joint_positions[cut.tracked] == whole.joint_positions[whole.tracked]).all()
    assert any("recovered from damage" in note for note in cut.info.notes)
    with pytest.raises(DamagedInput, match="damaged: "):
        read_session_mcap(path, strict=True)


def test_a_chunk_failing_its_check_is_dropped_whole(capsys, monkeypatch, tmp_path: Path) -> None:
    path, chunk_end = session_mcap(capsys, monkeypatch, tmp_path)
    total = sum(1 for _ in raw_messages(path))
    data = bytearray(path.read_bytes())
    data[chunk_end - 100] ^= 0xFF  # inside the zstd chunk: the summary survives and says what it held
    path.write_bytes(bytes(data))
    salvaged = salvage_log(path, tmp_path)
    assert salvaged is not None
    recovery = salvaged[1]
    assert (recovery.messages_read, recovery.dropped_messages, recovery.estimated) == (0, total, False)


def test_inspect_reports_the_damage(capsys, tmp_path: Path) -> None:
    log, storage = make_log(tmp_path, "ros1")
    data = storage.read_bytes()
    expected = complete_before(data, raw_messages(log), len(data) // 2)
    storage.write_bytes(data[: len(data) // 2])
    assert cli.main(["inspect", str(log), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["message_count"] == expected and doc["damage"]["messages_read"] == expected
    assert doc["notes"][0].startswith(f"{log}: recovered from damage")


def test_third_party_bag_cut_in_half(third_party: Path, tmp_path: Path) -> None:
    bag = tmp_path / "example.bag"
    data = (third_party / "example.bag").read_bytes()
    expected = complete_before(data, raw_messages(third_party / "example.bag"), len(data) // 2)
    bag.write_bytes(data[: len(data) // 2])
    (tmp_path / "scratch").mkdir()
    salvaged = salvage_log(bag, tmp_path / "scratch")
    assert salvaged is not None and salvaged[1].messages_read == expected


def test_sessions_parquet_has_the_recovery_columns(tmp_path: Path) -> None:
    log, _ = make_log(tmp_path, "ros1")
    session, _ = read_rosbag(log)
    pq.write_table(session_row(session), tmp_path / "s.parquet")
    row = pq.read_table(tmp_path / "s.parquet").to_pylist()[0]
    assert (row["recovered"], row["dropped_messages"], row["lost_seconds"]) == (False, None, None)


def test_a_strict_run_refuses_a_damaged_log_it_shares_the_cache_with(capsys, tmp_path: Path) -> None:
    """`atcrf run` converts a cut log as far as valid; `atcrf run --strict` refuses the same
    cache entry (the damage is a fact of the entry, not a key ingredient, so nothing reruns)."""
    logs = tmp_path / "logs"
    logs.mkdir()
    log, _ = make_log(logs, "ros1")
    data = log.read_bytes()
    log.write_bytes(data[: len(data) // 2])
    ws = tmp_path / "ws"
    assert cli.main(["init", "--workspace", str(ws), "--source", f"rosbag:{logs}"]) == 0
    capsys.readouterr()
    assert cli.main(["run", "--workspace", str(ws), "--until", "convert", "--quiet", "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    assert (first["ran"], first["failed"]) == (1, 0)
    assert cli.main(["run", "--workspace", str(ws), "--until", "convert", "--quiet", "--strict", "--json"]) == 1
    out, err = capsys.readouterr()
    strict = json.loads(out)
    assert (strict["ran"], strict["failed"]) == (0, 1)
    assert f"{log}: recovered from damage" in err and "refused by --strict" in err
    assert cli.main(["run", "--workspace", str(ws), "--until", "convert", "--quiet", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["cached"] == 1


def test_a_chunk_claiming_a_terabyte_is_refused_before_anything_is_allocated(tmp_path: Path) -> None:
    """The first chunk's uncompressed_size (after opcode, length and two stamps) set to 2**40:
    refused from the header, naming the file, the byte and the bound, by the check and by the
    readers that run it."""
    import struct

    from stages.salvage import MAX_CHUNK_BYTES, OversizedRecord, check_mcap_bounds

    log, _ = make_log(tmp_path, "mcap")
    data = bytearray(log.read_bytes())
    pos = 8  # after the magic
    while data[pos] != 0x06:  # step over the records before the first chunk
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    struct.pack_into("<Q", data, pos + 9 + 16, 1 << 40)
    log.write_bytes(bytes(data))
    expected = f"{log}:byte {pos}: the chunk claims {1 << 40} bytes (expected at most {MAX_CHUNK_BYTES}"
    with pytest.raises(OversizedRecord) as caught:
        check_mcap_bounds(log)
    assert str(caught.value).startswith(expected)
    with pytest.raises(OversizedRecord):
        read_rosbag(log)
