"""Building catalog.duckdb.

Parquet results are views (read at query time, hive partitions restored): sessions, frames,
object_frames, predictions, fold_metrics, hyperparameters (the fit step's inner cross-validation
and chosen C and loss per fold), anticipations (runs of anticipated future frames with
their truth), object_anticipations, next_segment, anticipated_trajectories, online_detection (Table 3's labels),
trajectory_errors (Fig. 13's distances) and decisions (the robot's response decisions). The
ledger is copied into tables: runs, steps. The
file is built beside the workspace's state and renamed into place, so a reader never sees a
half-built catalog and two runs finishing at once simply replace each other's (equal) catalogs;
a full disk removes the half-built file and keeps the previous catalog.
"""

from __future__ import annotations

import os
from pathlib import Path

from catalog.queries import NAMED_QUERIES
from stages.disk import writing

# view name -> (glob under results/, Arrow schema as "module:attribute", hive partitioned)
PARQUET_VIEWS: dict[str, tuple[str, str, bool]] = {
    "sessions": ("sessions/*.parquet", "schemas.tables:SESSIONS_SCHEMA", False),
    "frames": ("frames/*/*.parquet", "schemas.tables:FRAMES_SCHEMA", True),
    "object_frames": ("object_frames/*/*.parquet", "schemas.tables:OBJECT_FRAMES_SCHEMA", True),
    "predictions": ("predictions/*.parquet", "schemas.detection_tables:PREDICTIONS_SCHEMA", False),
    "segment_predictions": ("segment_predictions/*.parquet", "schemas.detection_tables:PREDICTIONS_SCHEMA", False),
    "fold_metrics": ("metrics/*.parquet", "schemas.detection_tables:METRICS_SCHEMA", False),
    "hyperparameters": ("hyperparameters/*.parquet", "schemas.detection_tables:HYPERPARAMETERS_SCHEMA", False),
    "anticipations": ("anticipations/*.parquet", "schemas.anticipation_tables:ANTICIPATIONS_SCHEMA", False),
    "object_anticipations": (
        "object_anticipations/*.parquet",
        "schemas.anticipation_tables:OBJECT_ANTICIPATIONS_SCHEMA",
        False,
    ),
    "next_segment": ("next_segment/*.parquet", "schemas.anticipation_tables:NEXT_SEGMENT_SCHEMA", False),
    "anticipated_trajectories": (
        "anticipated_trajectories/*.parquet",
        "schemas.anticipation_tables:ANTICIPATED_TRAJECTORIES_SCHEMA",
        False,
    ),
    "online_detection": ("online_detection/*.parquet", "schemas.anticipation_tables:ONLINE_DETECTION_SCHEMA", False),
    "trajectory_errors": (
        "trajectory_errors/*.parquet",
        "schemas.anticipation_tables:TRAJECTORY_ERRORS_SCHEMA",
        False,
    ),
    "decisions": ("decisions/*.parquet", "schemas.response_tables:DECISIONS_SCHEMA", False),
}


def schema_named(name: str):
    import importlib

    module, attribute = name.split(":")
    return getattr(importlib.import_module(module), attribute)


def sql_string(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def parquet_view(con, name: str, results: Path, glob: str, schema, hive: bool) -> None:
    """A view over the files, columns in the schema's order; an empty table when none exist."""
    files = sorted(results.glob(glob))
    if not files:
        create_empty(con, name, schema)
        return
    columns = ", ".join(f'"{f.name}"' for f in schema)
    options = ", hive_partitioning = true, hive_types = {'subject': VARCHAR}" if hive else ""
    pattern = sql_string(str(results.resolve() / glob))
    con.execute(f"create view {name} as select {columns} from read_parquet({pattern}{options})")


DUCKDB_TYPES = {
    "bool": "BOOLEAN",
    "uint8": "UTINYINT",
    "int32": "INTEGER",
    "int64": "BIGINT",
    "double": "DOUBLE",
    "string": "VARCHAR",
    "timestamp[us, tz=UTC]": "TIMESTAMPTZ",
}


def duckdb_type(arrow_type) -> str:
    import pyarrow as pa

    if pa.types.is_list(arrow_type):
        return duckdb_type(arrow_type.value_type) + "[]"
    return DUCKDB_TYPES[str(arrow_type)]


def column_types(schema) -> dict[str, str]:
    return {f.name: duckdb_type(f.type) for f in schema}


def create_empty(con, name: str, schema) -> None:
    columns = ", ".join(f'"{n}" {t}' for n, t in column_types(schema).items())
    con.execute(f"create table {name} ({columns})")


def ledger_tables(con, ledger) -> None:
    """runs from the run.json files (few; statuses of dead runs corrected in Python), steps read
    by DuckDB straight from the JSON lines (many; a killed run's cut-short last line skipped)."""
    from schemas.tables import RUNS_SCHEMA, STEPS_SCHEMA

    create_empty(con, "runs", RUNS_SCHEMA)
    runs = ledger.runs()
    if runs:
        names = list(column_types(RUNS_SCHEMA))
        con.executemany(
            f"insert into runs values ({', '.join('?' * len(names))})", [tuple(r.get(n) for n in names) for r in runs]
        )
    files = ledger.step_files()
    if not files:
        create_empty(con, "steps", STEPS_SCHEMA)
        return
    types = column_types(STEPS_SCHEMA)
    struct = "{" + ", ".join(f"{sql_string(n)}: {sql_string(t)}" for n, t in types.items()) + "}"
    paths = "[" + ", ".join(sql_string(str(f)) for f in files) + "]"
    con.execute(
        f"create table steps as select {', '.join(types)} from read_json({paths}, format = 'newline_delimited', "
        f"columns = {struct}, ignore_errors = true) order by run_id, finished_at"
    )


def build_catalog(out_path: Path, results: Path, ledger, tmp_dir: Path) -> Path:
    import duckdb

    tmp_dir.mkdir(parents=True, exist_ok=True)
    tmp = tmp_dir / f"catalog.{os.getpid()}.duckdb"
    tmp.unlink(missing_ok=True)
    with writing(out_path, partial=tmp):
        con = duckdb.connect(str(tmp))
        try:
            for name, (glob, schema_name, hive) in PARQUET_VIEWS.items():
                parquet_view(con, name, results, glob, schema_named(schema_name), hive)
            ledger_tables(con, ledger)
            for name, query in NAMED_QUERIES.items():
                con.execute(f"create view {name} as {query}")
            con.execute("checkpoint")  # into the file now: a close that cannot checkpoint says nothing
        finally:
            con.close()
            Path(f"{tmp}.wal").unlink(missing_ok=True)
    os.replace(tmp, out_path)
    return out_path
