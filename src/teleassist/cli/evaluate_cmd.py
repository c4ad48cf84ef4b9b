"""`teleassist evaluate ACTION`: evaluations of the science against recorded data, one module per job (entry-point group ``teleassist.evaluate_commands``)."""

from __future__ import annotations

import argparse
from importlib.metadata import entry_points

from teleassist.cli import Command

GROUP = "teleassist.evaluate_commands"


def _add(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        command = ep.load()
        if not isinstance(command, Command):
            continue
        p = sub.add_parser(ep.name, help=command.help, description=command.description or command.help)
        command.add_arguments(p)
        p.set_defaults(_evaluate_run=command.run)


def _run(args: argparse.Namespace) -> int:
    return int(args._evaluate_run(args) or 0)


COMMAND = Command(
    help="evaluate inference methods on recorded calibration data (see `teleassist evaluate --help`)", add_arguments=_add, run=_run
)
