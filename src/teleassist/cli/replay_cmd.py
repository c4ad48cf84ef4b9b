"""`teleassist replay`: re-publish a logged session from the lake (speed, streams, time range, loop, other session)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from teleassist.cli import Command, bus_tool
from teleassist.cli.lake_export_cmd import add_stream_arguments, selected_streams

DESCRIPTION = """\
Re-publishes the messages of --session (read from --lake) in the order and at the pace the logger received
them. --streams picks what to replay (default: every logged stream except heartbeats), so replaying the
inputs of a session into another one where only inference and policy run replaces the live sources, and
--override changes a field on the way. Counterfactual analysis of a no-assistance session s1:
  teleassist replay --session s1 --as-session s1-cf --streams measured,state,control --override control.policy=corrective
re-runs its measured inputs, robot states and per-trial settings through the corrective policy."""


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--as-session", metavar="ID", help="publish under this session id (default: the logged one)")
    add_stream_arguments(parser)
    parser.add_argument("--speed", type=float, default=1.0, metavar="X", help="time scale, 2 = twice as fast (default 1)")
    parser.add_argument("--fast", action="store_true", help="as fast as the bus accepts (same as --speed 0)")
    parser.add_argument(
        "--start", type=float, default=0.0, metavar="S", help="begin S seconds after the session's first message (default 0)"
    )
    parser.add_argument("--end", type=float, metavar="S", help="end S seconds after the session's first message (default: the end)")
    parser.add_argument(
        "--loop", type=int, default=1, metavar="N", help="passes over the selection, 0 = until Ctrl-C (default 1; needs --restamp)"
    )
    parser.add_argument("--restamp", action="store_true", help="fresh headers from this replay (default: original headers, byte for byte)")
    parser.add_argument(
        "--override",
        action="append",
        default=[],
        metavar="STREAM.FIELD=VALUE",
        help="replayed messages of STREAM carry VALUE (TOML, else text) in FIELD (repeatable)",
    )
    parser.add_argument(
        "--wait", type=float, default=2.0, metavar="S", help="wait up to S seconds for subscribers on every key before starting (default 2)"
    )
    bus_tool.add_arguments(parser)


def _run(args: argparse.Namespace) -> int:
    from teleassist.cli.lake_cmd import lake_path
    from teleassist.errors import UsageError
    from teleassist.lake import reader
    from teleassist.lake.replay import DEFAULT_EXCLUDED, ReplayOptions, replay

    if not args.session:
        raise UsageError("--session is required: the logged session to replay")
    dep = bus_tool.deployment(args)
    lake = lake_path(argparse.Namespace(lake=Path(dep.lake)))
    streams = selected_streams(args, reader.session_streams(lake, args.session), DEFAULT_EXCLUDED)
    if not streams:
        raise UsageError(f"nothing to replay: session {args.session!r} has none of the selected streams in {lake}")
    opts = ReplayOptions(
        overrides=tuple(_override(o) for o in args.override),
        session=args.session,
        streams=tuple(streams),
        start_s=args.start,
        end_s=args.end,
        speed=0.0 if args.fast else args.speed,
        loop=args.loop,
        as_session=args.as_session,
        restamp=args.restamp,
        wait_matched_s=args.wait,
    )
    node = bus_tool.node(args, "replay", dep)
    node.install_signal_handlers()
    with node:
        stats = replay(node, lake, opts)
    for key in stats.unmatched:
        sys.stderr.write(f"teleassist replay: warning: no subscriber on {key} when the replay started\n")
    sys.stdout.write(f"replayed {stats.published} messages on {stats.keys} keys in {stats.duration_s:.2f} s ({stats.passes} pass(es))\n")
    return 0


def _override(text: str) -> tuple[object, str, object]:
    from teleassist.errors import UsageError
    from teleassist.runtime.config import parse_value
    from teleassist.schemas import Stream

    target, sep, value = text.partition("=")
    stream, dot, field = target.strip().partition(".")
    if not sep or not dot or not field:
        raise UsageError(f"--override expects STREAM.FIELD=VALUE, got {text!r}")
    try:
        return Stream(stream), field, parse_value(value.strip())
    except ValueError:
        raise UsageError(f"--override: unknown stream {stream!r}; one of {', '.join(s.value for s in Stream)}") from None


COMMAND = Command(help="re-publish a logged session from the lake", add_arguments=_add, run=_run, description=DESCRIPTION)
