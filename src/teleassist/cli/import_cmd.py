"""`teleassist import`: convert an earlier study's logs into the lake, under the same streams as live sessions."""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command

DESCRIPTION = """\
NAME is an installed importer (entry-point group teleassist.importers; `teleassist plugins list --kind importer`).
A session already in the lake is refused unless --replace or --skip-existing is given."""


def _add(parser: argparse.ArgumentParser) -> None:
    from teleassist.plugins import available

    parser.add_argument("format", metavar="NAME", choices=available("importer"), help=f"importer: {', '.join(available('importer'))}")
    parser.add_argument("src", type=Path, metavar="SRC", help="the study folder")
    parser.add_argument("--lake", type=Path, required=True, metavar="DIR", help="lake folder to write into (required; created if missing)")
    parser.add_argument(
        "--participant", action="append", metavar="ID", help="import only this subject (repeatable; default: every subject found)"
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--replace", action="store_true", help="re-import sessions already in the lake, atomically replacing their files (default: refuse)"
    )
    group.add_argument("--skip-existing", action="store_true", help="leave sessions already in the lake as they are (default: refuse)")
    parser.add_argument("--jobs", type=int, default=None, metavar="N", help="worker processes, one subject each (default: one per core)")


def _run(args: argparse.Namespace) -> int:
    from teleassist.errors import UsageError
    from teleassist.plugins import load_importer

    if args.jobs is not None and args.jobs < 1:
        raise UsageError("--jobs must be >= 1")
    importer = load_importer(args.format)
    lines = importer.run(
        args.src,
        args.lake,
        participants=args.participant,
        replace_existing=args.replace,
        skip_existing=args.skip_existing,
        processes=args.jobs,
    )
    for line in lines:
        print(line)
    return 0


COMMAND = Command(help="import an earlier study's logs into the lake", description=DESCRIPTION, add_arguments=_add, run=_run)
