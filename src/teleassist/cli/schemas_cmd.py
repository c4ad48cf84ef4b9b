"""`teleassist schemas`: export the JSON Schema generated from the message Structs."""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command


def _add(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    export = sub.add_parser("export", help="write one JSON Schema file per message, plus index.json, into DIR")
    export.add_argument("dir", type=Path, metavar="DIR", help="output directory (created if missing)")
    sub.add_parser("list", help="list every message type with its tag and stream")


def _run(args: argparse.Namespace) -> int:
    if args.action == "export":
        from teleassist.schemas.jsonschema import export

        for path in export(args.dir):
            print(path)
        return 0
    from teleassist.schemas import MESSAGE_TYPES, stream_of, tag_of

    for cls in MESSAGE_TYPES:
        print(f"{tag_of(cls):22} {stream_of(cls).value:12} {cls.__name__}")
    return 0


COMMAND = Command(help="export or list the bus message schemas", add_arguments=_add, run=_run)
