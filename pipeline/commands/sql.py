"""`atcrf sql "QUERY" [--format table|csv|json]`: query the workspace catalog.

Tables and views: sessions, frames, object_frames, runs, steps, and the named queries of
catalog.queries (e.g. failed_steps, sessions_per_subject). `--list` names them all.
"""

from __future__ import annotations

from pipeline.commands import options
from stages.errors import EXIT_OK, UsageError


def register(sub) -> None:
    p = sub.add_parser("sql", help="run SQL against the workspace catalog (DuckDB)")
    options.add_workspace(p)
    p.add_argument("query", nargs="?", help='e.g. "select subject, count(*) from sessions group by 1"')
    options.add_format(p)
    p.add_argument("--list", action="store_true", help="list the catalog's tables and views")
    p.set_defaults(func=run)


def run(args) -> int:
    from catalog.query import format_rows, run_query
    from pipeline import workflow, workspace

    ws = workspace.load(args.workspace)
    if not ws.catalog_path.is_file():
        workflow.refresh(ws)
    if args.list:
        query = "select table_name as name, table_type as kind from information_schema.tables order by 1"
    elif args.query:
        query = args.query
    else:
        raise UsageError('atcrf sql needs a QUERY (or --list), e.g. atcrf sql "select * from sessions"')
    import duckdb

    try:
        names, rows = run_query(ws.catalog_path, query)
    except duckdb.Error as exc:
        raise UsageError(f"sql: {str(exc).splitlines()[0]}") from None
    if names:
        print(format_rows(names, rows, options.table_format(args)))
    return EXIT_OK
