"""`teleassist lake compact`: merge small parts, safe alongside a live logger and live readers."""

from __future__ import annotations

import argparse
import sys

from teleassist.cli import Command
from teleassist.cli.lake_cmd import add_lake_argument, lake_path


def _add(parser: argparse.ArgumentParser) -> None:
    add_lake_argument(parser)
    parser.add_argument("--session", metavar="ID", help="only this session (default: all)")
    parser.add_argument("--dataset", metavar="NAME", help="only this stream or table, e.g. measured or _gaps (default: all)")
    parser.add_argument("--min-files", type=int, default=2, metavar="N", help="compact a partition with at least N small parts (default 2)")
    parser.add_argument("--small-mb", type=float, default=16, metavar="MB", help="parts below this size are small, MB (default 16)")
    parser.add_argument("--target-mb", type=float, default=128, metavar="MB", help="merged parts grow to about this size, MB (default 128)")


def _run(args: argparse.Namespace) -> int:
    from teleassist.errors import UsageError
    from teleassist.lake.compact import CompactPolicy, compact_lake
    from teleassist.lake.tables import DATASETS

    if args.dataset and args.dataset not in DATASETS:
        raise UsageError(f"unknown dataset {args.dataset!r}; one of {', '.join(DATASETS)}")
    if args.min_files < 2:
        raise UsageError("--min-files must be at least 2")
    policy = CompactPolicy(min_files=args.min_files, small_bytes=int(args.small_mb * 1e6), target_bytes=int(args.target_mb * 1e6))
    results = compact_lake(lake_path(args), policy, dataset=args.dataset, session=args.session)
    for r in results:
        sys.stdout.write(f"{r.partition}: {r.replaced} parts -> {len(r.merged)} ({r.rows} rows)\n")
    sys.stdout.write(f"compacted {len(results)} partition(s)\n")
    return 0


COMMAND = Command(help="merge the small parts of a lake's partitions (safe while a logger writes)", add_arguments=_add, run=_run)
