"""The command-line reference (`docs/cli.md`), rendered from the parsers themselves.

The reference is the ``--help`` of every verb and sub-verb, so it cannot say
something the tool does not do; ``tests/test_cli_reference.py`` fails when the
committed file drifts from the parsers (``TELEASSIST_UPDATE_GOLDEN=1`` rewrites
it). Only verbs shipped by the ``teleassist`` distribution are included: a
lab's plugin verbs belong in that plugin's documentation.

    python -m teleassist.cli.reference > docs/cli.md
"""

from __future__ import annotations

import argparse
import functools
import os
from collections.abc import Iterator
from importlib.metadata import entry_points

from teleassist.cli import COMMAND_GROUP, build_parser

WIDTH = 100
"""Help text is wrapped at a fixed width so the file does not depend on the terminal."""


def _builtin_verbs() -> set[str]:
    return {ep.name for ep in entry_points(group=COMMAND_GROUP) if ep.dist is not None and ep.dist.name == "teleassist"}


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _walk(parser: argparse.ArgumentParser, depth: int) -> Iterator[tuple[int, argparse.ArgumentParser]]:
    yield depth, parser
    for child in _subcommands(parser).values():
        yield from _walk(child, depth + 1)


def _help(parser: argparse.ArgumentParser) -> str:
    parser.formatter_class = functools.partial(parser.formatter_class, width=WIDTH)
    return parser.format_help().rstrip()


def render() -> str:
    """The whole reference as Markdown: one section per verb, nested verbs below it."""
    # argparse reads $COLUMNS for some layout decisions; pin it for the rendering.
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(WIDTH)
    try:
        root = build_parser()
        builtin = _builtin_verbs()
        out = [
            "# Command-line reference",
            "",
            "Generated from the parsers by `python -m teleassist.cli.reference > docs/cli.md`;",
            "`tests/test_cli_reference.py` fails when it drifts. `teleassist COMMAND --help` says the same.",
            "",
            "```",
            _help(root),
            "```",
        ]
        for name, verb in _subcommands(root).items():
            if name not in builtin:
                continue
            for depth, parser in _walk(verb, 2):
                out += ["", f"{'#' * min(depth, 4)} `{parser.prog}`", "", "```", _help(parser), "```"]
        return "\n".join(out) + "\n"
    finally:
        if saved is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = saved


if __name__ == "__main__":
    print(render(), end="")
