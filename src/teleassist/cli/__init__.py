"""The ``teleassist`` command: a dispatcher over verbs found by entry point.

Each subcommand is a :class:`Command` registered under the entry-point group
``teleassist.commands`` (built-ins included, like rosbag2's verbs), so a verb
is one small module with a help line, its arguments and a ``run`` function.
The core raises :class:`~teleassist.errors.TeleassistError`; only this module
turns an error into one line on stderr and an exit code.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points

from teleassist import __version__
from teleassist.errors import TeleassistError, UsageError

COMMAND_GROUP = "teleassist.commands"


@dataclass(frozen=True)
class Command:
    """A subcommand: ``help`` is its one-line summary in ``teleassist --help``."""

    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    description: str | None = None


def command_group(group: str, *, help: str) -> Command:
    """A verb whose actions are Commands found under the entry-point group ``group`` (``teleassist lake ACTION``)."""

    def add(parser: argparse.ArgumentParser) -> None:
        sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
        for ep in sorted(entry_points(group=group), key=lambda e: e.name):
            command = ep.load()
            if not isinstance(command, Command):
                continue
            p = sub.add_parser(ep.name, help=command.help, description=command.description or command.help)
            command.add_arguments(p)
            p.set_defaults(_action_run=command.run)

    return Command(help=help, add_arguments=add, run=lambda args: int(args._action_run(args) or 0))


class ArgumentParser(argparse.ArgumentParser):
    """An argparse parser whose mistakes are one line, not a usage dump."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')", prog=self.prog)


def _load_commands(only: str | None = None) -> dict[str, tuple[EntryPoint, Command]]:
    """Every installed verb, or only the one named ``only`` when one is (see :func:`build_parser`)."""
    found = sorted(entry_points(group=COMMAND_GROUP), key=lambda e: e.name)
    if any(ep.name == only for ep in found):
        found = [ep for ep in found if ep.name == only]
    commands: dict[str, tuple[EntryPoint, Command]] = {}
    for ep in found:
        try:
            command = ep.load()
        except Exception as exc:  # a broken third-party verb must not take the tool down
            print(f"teleassist: warning: command '{ep.name}' ({ep.value}) failed to load: {exc}", file=sys.stderr)
            continue
        if not isinstance(command, Command):
            print(f"teleassist: warning: command '{ep.name}' ({ep.value}) is not a teleassist.cli.Command", file=sys.stderr)
            continue
        commands[ep.name] = (ep, command)
    return commands


def build_parser(command: str | None = None) -> ArgumentParser:
    """The whole command line, or only ``command``'s verb when it is one (``main`` with a verb first).

    Each verb's module imports what it needs (Polars, SciPy, DuckDB, ...): all of them cost a service process ~1.5 s of CPU
    at every start, before it does anything; a missing or misspelt verb still gets the whole parser and its message.
    """
    parser = ArgumentParser(
        prog="teleassist",
        description="Interface-aware assistance for assistive-robot teleoperation.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"teleassist {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=ArgumentParser)
    for name, (_, verb) in _load_commands(command).items():
        p = sub.add_parser(name, help=verb.help, description=verb.description or verb.help)
        verb.add_arguments(p)
        p.set_defaults(_run=verb.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (tests call this in process)."""
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        parser = build_parser(argv[0] if argv else None)
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        return int(args._run(args) or 0)
    except TeleassistError as exc:
        prog = getattr(exc, "prog", None) or "teleassist"
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `teleassist echo ... | head`
        return 0
    except Exception as exc:  # a bug: still one line, with the traceback on request
        if os.environ.get("TELEASSIST_DEBUG"):
            raise
        print(f"teleassist: internal error: {type(exc).__name__}: {exc} (set TELEASSIST_DEBUG=1 for a traceback)", file=sys.stderr)
        return 70
