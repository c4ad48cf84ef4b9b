"""`teleassist lake export`: one session to CSV files or an MCAP file (Foxglove)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from teleassist.cli import Command
from teleassist.cli.lake_cmd import add_lake_argument, lake_path

if TYPE_CHECKING:
    from teleassist.schemas import Stream


def add_stream_arguments(parser: argparse.ArgumentParser) -> None:
    """--streams / --exclude, shared with `teleassist replay`."""
    parser.add_argument("--streams", metavar="LIST", help="comma-separated streams, e.g. measured,decision (default: all logged)")
    parser.add_argument("--exclude", metavar="LIST", default="", help="comma-separated streams to leave out (default: none)")


def selected_streams(args: argparse.Namespace, available: Sequence[Stream], default_excluded: Sequence[Stream] = ()) -> list[Stream]:
    """The streams of --streams (default: ``available`` less ``default_excluded``) less those of --exclude, validated."""
    from teleassist.errors import UsageError
    from teleassist.schemas import Stream

    def parse(text: str) -> list[Stream]:
        out = []
        for name in filter(None, (t.strip() for t in text.split(","))):
            try:
                out.append(Stream(name))
            except ValueError:
                raise UsageError(f"unknown stream {name!r}; one of {', '.join(s.value for s in Stream)}") from None
        return out

    chosen = parse(args.streams) if args.streams else [s for s in available if s not in default_excluded]
    excluded = set(parse(args.exclude))
    return [s for s in chosen if s not in excluded]


def _add(parser: argparse.ArgumentParser) -> None:
    add_lake_argument(parser)
    parser.add_argument("--session", required=True, metavar="ID", help="the session to export (required)")
    parser.add_argument("--format", choices=["csv", "mcap"], required=True, help="csv: OUT/<stream>.csv; mcap: one OUT file (required)")
    parser.add_argument("--out", type=Path, required=True, metavar="PATH", help="output folder (csv) or file (mcap) (required)")
    add_stream_arguments(parser)
    parser.add_argument(
        "--ros2",
        choices=["off", "also", "only"],
        default="also",
        help="mcap: ROS 2-typed channels (Odometry, Twist, Joy; cdr, ros2msg) besides (also: for Foxglove), instead of "
        "(only: the ROS 2 profile, for ros2 bag and rosbags) or without (off) teleassist's JSON channels; needs the ros2 extra "
        "(default also)",
    )
    parser.add_argument(
        "--distro",
        choices=["humble", "iron", "jazzy", "kilted"],
        default="jazzy",
        help="ROS 2 message definitions of --ros2 (default jazzy)",
    )


def _run(args: argparse.Namespace) -> int:
    from teleassist.errors import LakeError
    from teleassist.lake import export, reader
    from teleassist.ros2.typestore import Ros2Unavailable

    lake = lake_path(args)
    streams = selected_streams(args, reader.session_streams(lake, args.session))
    if not streams:
        raise LakeError(f"session {args.session!r} has no selected streams in {lake}")
    if args.format == "csv":
        written = export.to_csv(lake, args.session, args.out, streams)
        for stream, rows in written.items():
            sys.stdout.write(f"{args.out / (stream.value + '.csv')}: {rows} rows\n")
    else:
        try:
            n = export.to_mcap(lake, args.session, args.out, streams, ros2=args.ros2, distro=args.distro)
        except Ros2Unavailable as exc:
            raise Ros2Unavailable(f"{exc}, or pass --ros2 off") from None
        sys.stdout.write(f"{args.out}: {n} messages\n")
    return 0


COMMAND = Command(help="export one session to CSV (one file per stream) or MCAP (Foxglove)", add_arguments=_add, run=_run)
