"""`teleassist pool`: pool lakes from many sites on object storage (push a lake, query the pool with DuckDB)."""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command


def _add(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    endpoint = argparse.ArgumentParser(add_help=False)
    endpoint.add_argument(
        "--endpoint-url",
        metavar="URL",
        help="S3-compatible endpoint, e.g. http://127.0.0.1:9000 (default: $AWS_ENDPOINT_URL, else AWS); credentials come from AWS_ACCESS_KEY_ID/AWS_SECRET_ACCESS_KEY",
    )
    p = sub.add_parser(
        "push", parents=[endpoint], help="upload a lake's finished, readable parts to s3://BUCKET/PREFIX/site=SITE/ (idempotent)"
    )
    p.add_argument("lake", type=Path, metavar="LAKE", help="local lake folder")
    p.add_argument("url", metavar="URL", help="the pool, s3://BUCKET[/PREFIX]")
    p.add_argument("--site", required=True, metavar="NAME", help="this lab's site name: its Hive partition in the pool (required)")
    p.add_argument("--dry-run", action="store_true", help="list what would be uploaded and removed; change nothing")
    q = sub.add_parser(
        "sql", parents=[endpoint], help="run one DuckDB query over the pool (views: one per stream, with site and session columns)"
    )
    q.add_argument("url", metavar="URL", help="the pool, s3://BUCKET[/PREFIX]")
    q.add_argument("query", nargs="?", metavar="QUERY", help="SQL (default: rows per stream, site and session)")
    q.add_argument(
        "--reader",
        choices=["auto", "httpfs", "arrow"],
        default="auto",
        help="how DuckDB reads S3: its httpfs extension (teleassist[s3]) or pyarrow's S3 file system (default: auto, httpfs if installed)",
    )


def _run(args: argparse.Namespace) -> int:
    from teleassist.lake import pool

    settings = pool.S3Settings.from_env(endpoint_url=args.endpoint_url)
    if args.action == "push":
        report = pool.push(args.lake, args.url, site=args.site, settings=settings, dry_run=args.dry_run)
        verb = "would upload" if args.dry_run else "uploaded"
        for url in report.uploaded:
            print(f"{verb} {url}")
        for url in report.removed:
            print(f"{'would remove' if args.dry_run else 'removed'} {url} (merged locally)")
        for path in report.unreadable:
            print(f"skipped {path}: not a readable Parquet file (see `teleassist lake doctor`)")
        print(
            f"{len(report.uploaded)} files {verb} ({report.bytes_uploaded} bytes), {report.already_there} already in the pool, {len(report.removed)} removed, {len(report.unreadable)} unreadable"
        )
        return 1 if report.unreadable else 0
    con = pool.connect(args.url, settings, reader=args.reader)
    if args.query:
        rel = con.sql(args.query)
        if rel is not None:
            print(rel)
        return 0
    for stream in pool.streams(con):
        for site, session, rows in con.sql(f'SELECT site, session, count(*) FROM "{stream}" GROUP BY ALL ORDER BY ALL').fetchall():
            print(f"{stream:14} site={site:16} session={session:24} {rows} rows")
    return 0


COMMAND = Command(
    help="pool lakes from many sites on S3-compatible object storage: push a lake, query the pool", add_arguments=_add, run=_run
)
