"""`teleassist lake ACTION`: tools over a lake folder, one module per job (entry-point group ``teleassist.lake_commands``)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from teleassist.cli import command_group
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


COMMAND = command_group(GROUP, help="inspect, check, compact and export a lake (see `teleassist lake --help`)")
