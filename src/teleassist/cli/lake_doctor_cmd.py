"""`teleassist lake doctor`: read every file, quarantine broken ones, land stranded WALs, report; exit 1 on findings."""

from __future__ import annotations

import argparse
import sys

from teleassist.cli import Command
from teleassist.cli.lake_cmd import add_lake_argument, lake_path


def _add(parser: argparse.ArgumentParser) -> None:
    add_lake_argument(parser)
    parser.add_argument("--dry-run", action="store_true", help="report only, change nothing (default: repair)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON (default: one line per finding)")


def _run(args: argparse.Namespace) -> int:
    import msgspec

    from teleassist.lake.doctor import examine

    report = examine(lake_path(args), dry_run=args.dry_run)
    if args.json:
        sys.stdout.write(msgspec.json.encode(report).decode() + "\n")
    else:
        for f in report.findings:
            sys.stdout.write(f"{f.path}: {f.problem} -> {f.action}\n")
        verdict = "healthy" if report.healthy else f"{len(report.findings)} finding(s)"
        sys.stdout.write(f"checked {report.files_checked} file(s), {report.rows_checked} row(s): {verdict}\n")
    return 0 if report.healthy else 1


COMMAND = Command(
    help="check every file of a lake, quarantine broken ones, land stranded WALs (exit 1 when anything was found)",
    add_arguments=_add,
    run=_run,
)
