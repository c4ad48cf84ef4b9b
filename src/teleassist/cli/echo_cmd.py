"""`teleassist echo STREAM`: one stream's messages as JSON lines, as they arrive."""

from __future__ import annotations

import argparse
import sys
import threading

from teleassist.cli import Command, bus_tool


def _add(parser: argparse.ArgumentParser) -> None:
    from teleassist.schemas import Stream

    parser.add_argument("stream", choices=[s.value for s in Stream], metavar="STREAM", help=f"one of {', '.join(s.value for s in Stream)}")
    parser.add_argument("--name", metavar="NAME", help="only this key name, e.g. the interface instance (default: all)")
    parser.add_argument("--all-sessions", action="store_true", help="every session on the bus (default: only --session)")
    parser.add_argument("--count", type=int, metavar="N", help="exit after N messages (default: no limit)")
    parser.add_argument("--duration", type=float, metavar="S", help="exit after S seconds (default: until Ctrl-C)")
    parser.add_argument("--meta", action="store_true", help='wrap each line as {"key_expr", "recv_ns", "msg"} (default: the message alone)')
    bus_tool.add_arguments(parser)


def _run(args: argparse.Namespace) -> int:
    import msgspec

    from teleassist.bus import signals
    from teleassist.errors import UsageError
    from teleassist.schemas import Stream, decoder, keys

    if args.count is not None and args.count <= 0:
        raise UsageError("--count must be positive")
    dep = bus_tool.deployment(args)
    stream = Stream(args.stream)
    session = "*" if args.all_sessions else keys.check_segment(dep.session, "session id")
    key = f"{keys.ROOT}/{session}/{stream.value}/{keys.check_segment(args.name, 'name') if args.name else '**'}"
    dec = decoder(stream)
    enc = msgspec.json.Encoder()
    done = threading.Event()
    printed = 0
    out = sys.stdout.buffer

    with bus_tool.node(args, "echo", dep) as node:
        sub = node.subscribe_raw(key)

        def read() -> None:
            nonlocal printed
            while batch := sub.recv_batch():
                for key_expr, payload, recv_ns in batch:
                    try:
                        msg = dec.decode(payload)
                    except (msgspec.ValidationError, msgspec.DecodeError) as exc:
                        sys.stderr.write(f"teleassist echo: {key_expr}: {exc}\n")
                        continue
                    line = enc.encode({"key_expr": key_expr, "recv_ns": recv_ns, "msg": msg}) if args.meta else enc.encode(msg)
                    out.write(line + b"\n")
                    printed += 1
                    if args.count is not None and printed >= args.count:
                        out.flush()
                        done.set()
                        return
                out.flush()

        reader = threading.Thread(target=read, name="echo-reader", daemon=True)
        reader.start()
        signals.wait(done, args.duration)  # a Ctrl-C is seen within 0.1 s whichever thread the kernel gave it to
        sub.close()
        reader.join(2.0)
    return 0


COMMAND = Command(help="print one stream's messages as JSON lines", add_arguments=_add, run=_run)
