"""`teleassist spy`: live per-key rate, bandwidth, losses and the last decoded message, refreshing in the terminal."""

from __future__ import annotations

import argparse
import shutil
import sys
import threading
import time

from teleassist.cli import Command, bus_tool


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--all-sessions", action="store_true", help="watch every session on the bus (default: only --session)")
    parser.add_argument("--interval", type=float, default=0.5, metavar="S", help="refresh period, seconds (default 0.5)")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until Ctrl-C; with --once 1.0)")
    parser.add_argument("--once", action="store_true", help="print one table after --duration and exit, no screen control (scripts, tests)")
    parser.add_argument("--json", action="store_true", help="with --once: print the rows as JSON lines")
    bus_tool.add_arguments(parser)


def _run(args: argparse.Namespace) -> int:
    import msgspec

    from teleassist.bus.spy import Spy, render
    from teleassist.errors import UsageError
    from teleassist.schemas import keys

    if args.json and not args.once:
        raise UsageError("--json needs --once")
    if args.interval <= 0:
        raise UsageError("--interval must be positive")
    dep = bus_tool.deployment(args)
    duration = args.duration if args.duration is not None else (1.0 if args.once else None)
    spy = Spy()
    lock = threading.Lock()
    with bus_tool.node(args, "spy", dep) as node:
        sub = node.subscribe_raw(keys.pattern(None if args.all_sessions else dep.session))

        def read() -> None:
            while batch := sub.recv_batch():
                with lock:
                    spy.feed(batch)

        reader = threading.Thread(target=read, name="spy-reader", daemon=True)
        reader.start()
        t0 = time.monotonic()
        with lock:
            spy.start(time.time_ns())
        live = not args.once and sys.stdout.isatty()
        while duration is None or time.monotonic() - t0 < duration:
            left = args.interval if duration is None else min(args.interval, duration - (time.monotonic() - t0))
            time.sleep(max(0.0, left))
            if args.once:
                continue
            with lock:
                rows = spy.snapshot(time.time_ns())
            width = shutil.get_terminal_size((120, 40)).columns
            screen = render(rows, width)
            sys.stdout.write(("\x1b[H\x1b[J" if live else "") + screen + "\n" + ("" if live else "\n"))
            sys.stdout.flush()
        if args.once:
            with lock:
                rows = spy.snapshot(time.time_ns())
            if args.json:
                for r in rows:
                    sys.stdout.write(msgspec.json.encode(r).decode() + "\n")
            else:
                sys.stdout.write(render(rows, shutil.get_terminal_size((160, 40)).columns) + "\n")
        sub.close()
        reader.join(2.0)
    return 0


COMMAND = Command(help="show live per-stream rate, bandwidth, losses and the last message of each key", add_arguments=_add, run=_run)
