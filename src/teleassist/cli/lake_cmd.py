"""`teleassist lake ACTION`: tools over a lake folder, one module per job (entry-point group ``teleassist.lake_commands``)."""

from __future__ import annotations

import argparse
import os
from importlib.metadata import entry_points
from pathlib import Path

from teleassist.cli import Command
from teleassist.errors import LakeError

GROUP = "teleassist.lake_commands"


def add_lake_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--lake", type=Path, metavar="DIR", help="lake folder (default: $TELEASSIST_LAKE, else ./lake)")


def lake_path(args: argparse.Namespace) -> Path:
    """The lake folder of ``--lake``/$TELEASSIST_LAKE/./lake; LakeError when it does not exist."""
    lake = Path(args.lake or os.environ.get("TELEASSIST_LAKE") or "lake")
    if not lake.is_dir():
        raise LakeError(f"lake folder {lake} does not exist (use --lake DIR or $TELEASSIST_LAKE)")
    return lake


def _add(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        command = ep.load()
        if not isinstance(command, Command):
            continue
        p = sub.add_parser(ep.name, help=command.help, description=command.description or command.help)
        command.add_arguments(p)
        p.set_defaults(_lake_run=command.run)


def _run(args: argparse.Namespace) -> int:
    return int(args._lake_run(args) or 0)


COMMAND = Command(help="inspect, check, compact and export a lake (see `teleassist lake --help`)", add_arguments=_add, run=_run)
